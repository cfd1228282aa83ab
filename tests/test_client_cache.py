"""The cache of unpacked clients stays bounded (:mod:`owpp_dash.server.client_cache`)."""

from __future__ import annotations

import os
import time
from pathlib import Path

from owpp_dash.server import client_cache, served_client

DAY = 86_400.0


def _client(base: Path, name: str, age_s: float, now: float) -> Path:
    d = base / name
    d.mkdir(parents=True)
    (d / "index.html").write_text("<html></html>")
    os.utime(d / "index.html", (now - age_s, now - age_s))
    return d


def test_old_clients_beyond_the_newest_few_are_removed_and_nothing_else(tmp_path: Path) -> None:
    now = time.time()
    base = tmp_path / served_client.CLIENT_DIR_NAME
    current = _client(base, "1.1.1-" + "0" * 16, 30 * DAY, now)     # served now, however old
    ages = {f"1.1.{k}-{k:016x}": (k + 2) * DAY for k in range(6)}    # 2, 3, ... 7 days unused
    dirs = {name: _client(base, name, age, now) for name, age in ages.items()}
    recent = _client(base, "1.0.0-" + "f" * 16, 0.5 * DAY, now)     # used within a day
    leftover = _client(base, "1.1.1-" + "a" * 16 + ".k3_x9q", 9 * DAY, now)  # a failed write
    other = base / "notes"
    other.mkdir()
    stray = base / "README"
    stray.write_text("mine")
    removed = client_cache.prune(base, current, now=now)
    kept = {d.name for d in base.iterdir()}
    # the served one, then the 3 most recently used (the one within a day and the 2- and 3-day ones)
    newest = sorted(ages, key=ages.get)[:2]
    assert kept == {current.name, recent.name, *newest, "notes", "README"}
    assert set(removed) == {dirs[n] for n in ages if n not in newest} | {leftover}
    assert stray.read_text() == "mine"


def test_a_client_used_within_a_day_is_kept_however_many_there_are(tmp_path: Path) -> None:
    now = time.time()
    base = tmp_path / "c"
    current = _client(base, "1.1.1-" + "0" * 16, 0.0, now)
    young = [_client(base, f"1.1.1-{k:016x}", 3600.0 * (k + 1), now) for k in range(1, 9)]
    assert client_cache.prune(base, current, now=now) == []
    assert all(d.is_dir() for d in young)


def test_mark_used_moves_a_client_to_the_front(tmp_path: Path) -> None:
    now = time.time()
    base = tmp_path / "c"
    old = [_client(base, f"1.1.1-{k:016x}", (10 + k) * DAY, now) for k in range(5)]
    client_cache.mark_used(old[-1])                   # the oldest, served again now
    current = _client(base, "1.1.1-" + "e" * 16, 0.0, now)
    client_cache.prune(base, current, keep=2)
    assert [d.is_dir() for d in old] == [False, False, False, False, True]


def test_prepare_marks_its_client_and_prunes_the_old_ones(tmp_path: Path) -> None:
    now = time.time()
    base = tmp_path / served_client.CLIENT_DIR_NAME
    stale = [_client(base, f"0.9.{k}-{k:016x}", (5 + k) * DAY, now) for k in range(client_cache.KEEP)]
    root = served_client.prepare(tmp_path, splash="<p>x</p>")
    assert root is not None and root.parent == base
    assert time.time() - (root / "index.html").stat().st_mtime < 60.0
    # the served one and the KEEP - 1 most recently used others stay; the oldest goes
    assert [d.is_dir() for d in stale] == [True] * (client_cache.KEEP - 1) + [False]
    again = served_client.prepare(tmp_path, splash="<p>x</p>")
    assert again == root and (root / "index.html").is_file()
