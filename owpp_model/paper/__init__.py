"""The paper's studies and tables: claim 3 redone (``claim3``), claim 3 over the
operating range (``claim3_atlas``) and the converter-model table (``converter_table``).
"""
