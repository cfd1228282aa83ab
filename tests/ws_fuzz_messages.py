"""Hostile websocket messages for tests/test_ws_fuzz.py (viser 1.1.1's wire format).

:func:`closing` makes frames viser cannot decode (it closes the sender);
:func:`decoded` makes messages that decode but no page would send, drawn
from :data:`DECODED` by weight. Both take a seeded ``random.Random``.
"""

from __future__ import annotations

import math
import random
from typing import Any

import msgspec

__all__ = ["closing", "decoded", "camera", "DECODED", "EVIL", "PROPS"]

EVIL = [math.nan, math.inf, -math.inf, 1e308, -1e308, 5e-324, -0.0, 2**63 - 1, -2**63, "1",
        "0.5", "nan", "", "x" * 100_000, "y" * 2_000_000, "é∞\x00", None, True, False, [], [1, 2], {"a": 1},
        {"value": {"value": [math.nan]}}, [[[[[]]]]], b"\x00\xff", 1, 0, -1]
PROPS = ["min", "max", "step", "options", "visible", "disabled", "label", "hint", "_impl",
         "update_cb", "uuid", "is_button", "removed", "order", "sync_cb", "container_uuid"]


def camera(**over: Any) -> dict[str, Any]:
    m = {"type": "ViewerCameraMessage", "wxyz": (1.0, 0.0, 0.0, 0.0), "position": (0.0, 0.0, 5.0),
         "fov": 0.9, "near": 0.01, "far": 1000.0, "image_height": 1000, "image_width": 480,
         "look_at": (0.0, 0.0, 0.0), "up_direction": (0.0, 0.0, 1.0)}
    return {**m, **over}


def closing(rng: random.Random) -> bytes | str:
    """A frame viser cannot turn into a message (it closes the connection)."""
    enc = msgspec.msgpack.encode
    kind = rng.randrange(9)
    if kind == 0:
        return bytes(rng.getrandbits(8) for _ in range(rng.randrange(1, 600)))
    if kind == 1:
        return "a text frame " * rng.randrange(1, 50)
    if kind == 2:
        return enc(rng.choice([1, -5, 1.5, "GuiUpdateMessage", None, [1, 2], [[{}]], True]))
    if kind == 3:
        return enc({"uuid": "x", "updates": {"value": 1}})
    if kind == 4:
        return enc({"type": rng.choice(["NoSuchMessage", "", 5, None, "Message", "__class__"])})
    if kind == 5:
        return enc({"type": "GuiUpdateMessage", "uuid": "x"})
    if kind == 6:
        return enc({"type": "GuiUpdateMessage", "uuid": "x", "updates": {}, "evil": 1})
    if kind == 7:
        key = rng.choice(["image_width", "image_height", "fov", "near"])
        bad = ["x", None, [1]] + ([math.nan, math.inf] if key.startswith("image") else [])
        return enc(camera(**{key: rng.choice(bad)}))
    if rng.random() < 0.5:
        return enc({"type": "ScenePointerMessage", "event_type": "click", "ray_origin": None,
                    "ray_direction": None, "screen_pos": 5, "modifier": None})
    return enc({"type": rng.choice(["NotificationShowMessage", "RunJavascriptMessage",
                                    "ResetGuiMessage", "GuiFormDirtyMessage"]),
                "uuid": "n", "source": "alert(1)", "dirty": True})


def _upd(uuid: Any, updates: Any) -> dict[str, Any]:
    return {"type": "GuiUpdateMessage", "uuid": uuid, "updates": updates}


def _evil_value(rng: random.Random, h: Any, **_: Any) -> dict:
    """A real id with a wrong-typed or non-finite value."""
    return _upd(h._impl.uuid, {"value": rng.choice(EVIL)})


def _off_options(rng: random.Random, own: list[Any], **_: Any) -> dict:
    d = rng.choice([h for h in own if getattr(h._impl.props, "options", None) is not None])
    near = str(d.options[0])                  # (the value itself may have been broken)
    return _upd(d._impl.uuid, {"value": rng.choice(["no such option", near + " ", near.upper(),
                                                    0, None, list(d.options)])})


def _other_props(rng: random.Random, h: Any, **_: Any) -> dict:
    ups = {p: rng.choice(EVIL) for p in rng.sample(PROPS, rng.randrange(1, 4))}
    if rng.random() < 0.5:
        ups["value"] = h.value
    return _upd(h._impl.uuid, ups)


def _victims_id(rng: random.Random, victim: list[Any], **_: Any) -> dict:
    v = rng.choice(victim)
    return _upd(v._impl.uuid, {"value": rng.choice([v.value, *EVIL[:6]])})


def _odd_types(rng: random.Random, h: Any, **_: Any) -> dict:
    uuid = h._impl.uuid
    return _upd(rng.choice(["", "no-such-id", "root", 5, None, [uuid], {"u": uuid}]),
                rng.choice([{"value": 1}, [("value", 1)], "value", None, {1: 2},
                            {"value": 1, 2: 3}, {(): 1}]))


def _share(rng: random.Random, **_: Any) -> dict:
    return {"type": rng.choice(["ShareUrlRequest", "ShareUrlDisconnect", "ReplayDoneMessage"])}


def _other_gui(rng: random.Random, h: Any, **_: Any) -> dict:
    t = rng.choice(["GuiButtonHoldMessage", "GuiFormSubmitMessage", "GuiFormDirtyMessage",
                    "CommandTriggerMessage", "GuiCloseModalMessage"])
    m: dict[str, Any] = {"type": t, "uuid": rng.choice([h._impl.uuid, "nope", [h._impl.uuid], 7])}
    if t == "GuiButtonHoldMessage":
        m["frequency"] = rng.choice([1e308, -1.0, 0.0, 5e-324])
    return m


def _upload(rng: random.Random, h: Any, **_: Any) -> dict:
    """Uploads to any element (viser would set its value to the file) and oversized ones."""
    if rng.random() < 0.5:
        return {"type": "FileTransferStartUpload", "source_component_uuid": h._impl.uuid,
                "transfer_uuid": rng.choice(["t", [1]]), "filename": "../../evil",
                "mime_type": "x", "part_count": rng.choice([0, -1, 10**9]),
                "size_bytes": rng.choice([0, -1, 10**15])}
    return {"type": "FileTransferPart", "source_component_uuid": h._impl.uuid,
            "transfer_uuid": rng.choice(["t", "u"]), "part_index": rng.choice([0, -1, 10**9]),
            "content": b"\x00" * rng.randrange(100)}


def _scene(rng: random.Random, nodes: list[str], **_: Any) -> dict:
    return {"type": "SceneNodeClickMessage", "name": rng.choice(nodes + ["/no/such"]),
            "instance_index": rng.choice([None, -1, 10**9]),
            "ray_origin": (math.nan, 0.0, 0.0), "ray_direction": (0.0, math.inf, 0.0),
            "screen_pos": (1e308, -1e308), "modifier": None}


def _odd_camera(rng: random.Random, **_: Any) -> dict:
    """Camera reports that decode: NaN, ±inf, huge or zero sizes."""
    return camera(**{rng.choice(["image_width", "image_height"]): rng.choice(
        [0, -1, 1, 10**12, 1e300, "7"]),
        rng.choice(["fov", "near", "far"]): rng.choice([math.nan, math.inf, -1.0, "nan"]),
        "position": rng.choice([(math.nan,) * 3, (1e308, 0.0, 0.0), (0.0, 0.0, 5.0)])})


def _server_bound(rng: random.Random, h: Any, **_: Any) -> dict:
    """Types only a server sends, and answers to requests never made."""
    if rng.random() < 0.3:
        return {"type": rng.choice(["RemoveNotificationMessage", "GuiRemoveMessage",
                                    "GuiCloseModalMessage"]), "uuid": rng.choice([h._impl.uuid, "n"])}
    return {"type": "LocalStorageGetItemResponseMessage", "value": rng.choice([None, "x" * 1000]),
            "error": None, "request_uuid": rng.choice(["r", h._impl.uuid])}


DECODED = [(_evil_value, 4), (_off_options, 1), (_other_props, 1), (_victims_id, 1),
           (_odd_types, 1), (_share, 1), (_other_gui, 1), (_upload, 1), (_scene, 1),
           (_odd_camera, 1), (_server_bound, 1)]
"""Kinds of decodable hostile messages and their weights."""


def decoded(rng: random.Random, own: list[Any], victim: list[Any], nodes: list[str]) -> dict:
    """A hostile message that decodes (the attacker's connection stays open)."""
    make = rng.choices([f for f, _ in DECODED], weights=[w for _, w in DECODED])[0]
    return make(rng, h=rng.choice(own), own=own, victim=victim, nodes=nodes)
