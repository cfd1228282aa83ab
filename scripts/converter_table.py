"""Print the converter-model table of docs/reproduction.md (markdown).

    PYTHONPATH=$PWD python scripts/converter_table.py
"""

from __future__ import annotations

from owpp_model.paper.claim3 import to_markdown
from owpp_model.paper.converter_table import converter_rows, converter_table

if __name__ == "__main__":
    print("<!-- converters:table -->\n" + to_markdown(converter_table(converter_rows())))
