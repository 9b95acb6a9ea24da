"""The file readers of the fuzz campaign: config and calibration TOML, and checkpoints."""

from __future__ import annotations

import copy
import io
import json
import math
import random
import struct
import tarfile
import warnings
import zipfile
from pathlib import Path
from typing import Any

import numpy as np

from fuzz.campaign import ROOT, Decoder, Input, coarse, mutate_bytes
from hal.config_schema import ConfigError

OLD_RUN = ROOT / "tests" / "pointing" / "data" / "old-build-6d007b5-run.tar.gz"

LONG = "x" * 20_000


def random_scalar(rng: random.Random, json_like: bool) -> Any:
    import datetime

    pool: list[Any] = [0, 1, -1, 7, 2**31, 2**32, 2**63 - 1, -(2**63), 2**64, 10**30, -(10**30),
                       0.0, -0.0, 0.5, 1e-300, 1e300, math.inf, -math.inf, math.nan, 1.5e-8,
                       True, False, "", "x", "1.5", "sim", "PCG64", "pointing.checkpoint", LONG,
                       "\u0000", "\u00e9\u4e2d", "\U0001F600", " ", "[1, 2]", "NaN"]
    if json_like:
        pool += [None, "\ud800", "\udfff"]
    else:
        pool += [datetime.datetime(1979, 5, 27, 7, 32), datetime.date(1979, 5, 27), datetime.time(7, 32),
                 datetime.datetime(2026, 12, 13, 10, 0, tzinfo=datetime.UTC)]
    return rng.choice(pool)


def random_value(rng: random.Random, json_like: bool, depth: int = 0) -> Any:
    r = rng.random()
    if r < 0.62 or depth > 3:
        return random_scalar(rng, json_like)
    if r < 0.78:
        return [random_value(rng, json_like, depth + 1) for _ in range(rng.randint(0, 4))]
    if r < 0.90:
        return {rng.choice(("a", "x", "format", "version", "", "0", "j1", "state", "é", "a.b")):
                random_value(rng, json_like, depth + 1) for _ in range(rng.randint(0, 3))}
    if r < 0.97:
        value: Any = rng.choice((0.0, 1, "x", []))
        for _ in range(rng.choice((9, 10, 12, 30, 60))):
            value = [value] if rng.random() < 0.7 else {"a": value}
        return value
    return [rng.choice((0.0, 1.0, 1)) for _ in range(rng.choice((100, 1000, 10_000)))]


def positions(tree: Any, rng: random.Random) -> tuple[Any, Any] | None:
    """A random (container, key) inside `tree`: walks down, stopping at each level by chance."""
    container, key = None, None
    node = tree
    while isinstance(node, (dict, list)) and node:
        keys = list(node) if isinstance(node, dict) else list(range(len(node)))
        container, key = node, rng.choice(keys)
        node = node[key]
        if rng.random() < 0.35:
            break
    return None if container is None else (container, key)


ODD_KEYS = ("unknown", "x", "", " ", "format", "version", "build", "é", "a.b", "0", "__class__", "sha256")


def mutate_tree(rng: random.Random, tree: Any, json_like: bool) -> str:
    """Change `tree` in place at one random position; returns what was done."""
    spot = positions(tree, rng)
    if spot is None:
        return "empty"
    container, key = spot
    old = container[key]
    op = rng.randrange(11)
    if op <= 3:
        container[key] = random_value(rng, json_like)
        return "value of another type"
    if op == 4:
        del container[key]
        return "removed"
    if op == 5 and isinstance(container, dict):
        container[rng.choice(ODD_KEYS)] = random_value(rng, json_like)
        return "key added"
    if op == 6:
        container[key] = [old] if rng.random() < 0.5 else {"a": old}
        return "wrapped"
    if op == 7 and isinstance(old, list):
        if old and rng.random() < 0.5:
            del old[rng.randrange(len(old)):]
        else:
            old.extend(copy.deepcopy(old[:rng.randint(1, 3)]) if old else [random_value(rng, json_like)])
        return "list resized"
    if op == 8 and isinstance(old, (int, float)) and not isinstance(old, bool):
        container[key] = rng.choice((-old, old + 1, old - 1, old * 1e9, old * 1e-9, 0, math.nan, math.inf,
                                     float(old), int(old) if math.isfinite(old) else 0, 2**63, -(2**63)))
        return "number changed"
    if op == 9:
        other = positions(tree, rng)
        if other is not None:
            container[key] = copy.deepcopy(other[0][other[1]])
            return "value of another field"
    if isinstance(old, str):
        container[key] = rng.choice((old[:rng.randint(0, len(old))], old + "x", old.upper(), old * 3, ""))
        return "text changed"
    container[key] = random_value(rng, json_like)
    return "value of another type"


def nested_text(rng: random.Random) -> str:
    depth = rng.choice((9, 10, 30, 200, 1000, 5000, 50_000))
    return rng.choice(("[" * depth + "]" * depth, "[" * depth + "1" + "]" * depth))


TOML_VALUES = ("1e400", "-1e400", "nan", "+inf", "-0.0", "0x7FFFFFFFFFFFFFFFFF", "99999999999999999999999999999",
               "1979-05-27T07:32:00Z", "07:32:00", "1979-05-27", "true", '"\\u0000"', "'''multi\nline'''",
               "[1, 'a', {x = 1}]", "{}", "[]", '"\\ud800"', "0b101", "1_000", "[[1, 2], [3]]", "{a = {b = 1}}",
               "[1.0, 2.0, 3.0]", "[30.0, 110.0]", '"sim"', "0o777", "1979-05-27 07:32:00", "[ ]", "{ x = [] }",
               "9" * 4300, "9" * 4301, "-" + "9" * 5000, "0x" + "F" * 2000, "1" + "0" * 5000 + ".0",
               "[" + "9" * 5000 + "]")


def toml_text_value(rng: random.Random) -> str:
    r = rng.random()
    if r < 0.15:
        return nested_text(rng)
    if r < 0.22:
        depth = rng.choice((9, 20, 300, 3000))
        return "{a = " * depth + "1" + "}" * depth
    if r < 0.27:
        return "[" + ", ".join(["1.0"] * rng.choice((100, 1000, 20_000))) + "]"
    if r < 0.30:
        return '"' + "x" * rng.choice((1000, 100_000)) + '"'
    return rng.choice(TOML_VALUES)


TOML_TOKENS = (b"[", b"]", b"=", b'"', b"\n[x]\n", b"\n", b"{", b"}", b",", b".", b"'''", b"#", b"\\", b"\xff",
               b"\xc3", b"\x00", b"nan", b"1e400")


def toml_mutation(rng: random.Random, text: str, tree: dict[str, Any]) -> tuple[bytes, str]:
    """A mutated TOML file made from a valid one (`text`, parsed as `tree`)."""
    import tomli_w

    family = rng.randrange(10)
    if family <= 2:
        return mutate_bytes(rng, text.encode(), tokens=TOML_TOKENS), "bytes of the TOML"
    if family <= 5:
        data = copy.deepcopy(tree)
        how = mutate_tree(rng, data, json_like=False)
        if rng.random() < 0.2:
            how += ", " + mutate_tree(rng, data, json_like=False)
        try:
            return tomli_w.dumps(data).encode(), f"tree: {how}"
        except (TypeError, ValueError, RecursionError):
            return text.encode(), "tree: could not be written, the valid file"
    lines = text.split("\n")
    if family <= 7:
        single = [i for i, line in enumerate(lines) if " = " in line and not line.rstrip().endswith("[")]
        if single:
            i = rng.choice(single)
            key = lines[i].split(" = ", 1)[0]
            lines[i] = f"{key} = {toml_text_value(rng)}"
            return "\n".join(lines).encode(), "value text replaced"
    if family == 8:
        headers = [i for i, line in enumerate(lines) if line.startswith("[")] or [0]
        i = rng.choice(headers) + 1
        key = rng.choice(("unknown", "a", "hue_deg", "j1", "seed", "backend", "x.y", '"quoted key"'))
        lines.insert(i, rng.choice((f"{key} = {toml_text_value(rng)}", f"[{key}]", f"[[{key}]]", lines[i - 1])))
        return "\n".join(lines).encode(), "line inserted"
    if rng.random() < 0.1:
        return text.encode() + b"#" * (1 << 20) + b"\n", "over-size file"
    return text.encode(), "the valid file"


class TomlReader(Decoder):
    """A reader of a TOML file: seeds, a path in tmpfs, mutations."""

    typed = (ConfigError,)
    seeds: list[tuple[str, Any]]

    def setup(self, work: Path) -> None:
        import tomllib

        super().setup(work)
        self.path = work / f"{self.name}.toml"
        self.parsed = [(text, tomllib.loads(text), mode) for text, mode in self.seeds]

    def generate(self, rng: random.Random, i: int) -> Input:
        text, tree, mode = rng.choice(self.parsed)
        raw, how = toml_mutation(rng, text, tree)
        return Input((raw, mode), coarse(how), raw, how)


class ConfigFuzz(TomlReader):
    name = "config"

    def setup(self, work: Path) -> None:
        import tomli_w

        from hal.registry import BACKENDS
        from pointing.setup import config

        defaults = config.as_dict(config.load(None))
        seeds = [(tomli_w.dumps(defaults), False)]
        for name, descriptor in BACKENDS.items():
            data = dict(defaults, backend=name)
            data[descriptor.section] = descriptor.options_model().model_dump(mode="json", exclude_none=True)
            seeds.append((tomli_w.dumps(data), False))
        with tarfile.open(OLD_RUN) as tar:
            seeds.append((tar.extractfile("config.toml").read().decode(), True))  # retired keys: recorded
        self.seeds = seeds
        self.load = config.load
        super().setup(work)

    def run(self, item: Input) -> str:
        raw, recorded = item.payload
        self.path.write_bytes(raw)
        self.load(self.path, recorded=recorded)
        return "accepted"


class CalibrationFuzz(TomlReader):
    name = "calibration"

    def setup(self, work: Path) -> None:
        from calibration import calfile
        from calibration.schema import (
            Calibration,
            CameraCal,
            ColourCal,
            CoverCal,
            EyeCal,
            JointLimitsCal,
            RestCal,
            ScaleCal,
            WorkspaceCal,
        )

        full = Calibration(
            created="2026-12-13T10:00:00+00:00", devices={"backend": "serial", "port": "/dev/ttyUSB0", "ids": "1-6"},
            camera=CameraCal(width_px=640, height_px=480, settings={"exposure": "100", "fourcc": "MJPG"},
                             frame_png="f.png"),
            hand=ColourCal(hue_deg=(15.0, 45.0), saturation_min=0.45, value_min=0.35, region_px=(320.0, 240.0),
                           area_px=150),
            object=ColourCal(hue_deg=(350.0, 10.0), saturation_min=0.5, value_min=0.3, region_px=(100.0, 80.0),
                             area_px=90),
            workspace=WorkspaceCal(box_px=(40.0, 30.0, 600.0, 450.0), residual_px=0.8, poses=12,
                                   plane_to_image=((900.0, 0.0, 320.0), (0.0, -900.0, 240.0), (0.0, 0.0, 1.0))),
            limits=JointLimitsCal(j1_deg=(30.0, 110.0), j2_deg=(60.0, 180.0)),
            rest=RestCal(pose_deg=(105.0, 70.0), hand_px=(500.0, 400.0), radius_px=25.0),
            eye=EyeCal(offset_m=0.34, pixel=(-50.0, 240.0)), scale=ScaleCal(px_per_m=1100.0),
            cover=CoverCal(threshold_px=9.0))
        minimal = Calibration(created="2026-12-13T10:00:00+00:00", devices={"backend": "sim"})
        seeds = []
        for cal in (full, minimal):
            path = work / "seed-calibration.toml"
            if path.exists():
                path.unlink()
            calfile.write(path, cal)
            text = path.read_text()
            seeds += [(text, True), (text, True), (text, False)]
        self.seeds = seeds
        self.read = calfile.read
        super().setup(work)

    def run(self, item: Input) -> str:
        raw, check_hash = item.payload
        self.path.write_bytes(raw)
        self.read(self.path, check_hash=check_hash)
        return "accepted"


# --- checkpoints -----------------------------------------------------------------------------

NPY_MAGIC = b"\x93NUMPY"


def npy_bytes(array: Any) -> bytes:
    buffer = io.BytesIO()
    np.lib.format.write_array(buffer, np.asanyarray(array), allow_pickle=True)
    return buffer.getvalue()


def npy_parts(member: bytes) -> tuple[str, bytes]:
    """(header text, data) of one .npy member (version 1 headers, as numpy writes them)."""
    length = struct.unpack_from("<H", member, 8)[0]
    return member[10:10 + length].decode("latin1"), member[10 + length:]


def npy_with_header(header: str, data: bytes, version: tuple[int, int] = (1, 0)) -> bytes:
    text = header.encode("latin1", "replace")
    pad = (-(len(NPY_MAGIC) + 4 + len(text) + 1)) % 64
    text = text + b" " * pad + b"\n"
    size = struct.pack("<H", len(text) & 0xFFFF) if version[0] == 1 else struct.pack("<I", len(text))
    return NPY_MAGIC + bytes(version) + size + text + data


def build_zip(members: list[tuple[str, bytes]]) -> bytes:
    buffer = io.BytesIO()
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")  # duplicate names are one of the mutations
        with zipfile.ZipFile(buffer, "w", zipfile.ZIP_STORED, allowZip64=True) as archive:
            for name, data in members:
                archive.writestr(name, data)
    return buffer.getvalue()


DESCRS = ("<f8", "<i8", "|b1", "<U5", "|O", "<c16", "|S3", "<M8[s]", "|V8", "<f2", ">f8", "<u8", "xyz", "", "<f8<",
          "[('a', '<f8')]", "<U0", "|u1", "<i4")
SHAPES = ("()", "(0,)", "(1,)", "(4,)", "(87, 87)", "(87,)", "(2**40,)", "(1099511627776,)", "(-1,)", "(4, 'a')",
          "(3, 3, 3)", "(100000000,)", "(2, -2)", "None", "(1.5,)", "(0, 0)", "(70216,)", "(9223372036854775807,)")
ODD_NAMES = ("map", "map.", "map..mran", "map.mran", "map.mran.theta.x", "meta.x", "x", "map.format.x", ".",
             "map.mran.P.T", "map. mran", "map.mran\u00e9", "", "meta", "map.format", "map.mran.format")
TEXT_POOL = ("\ud800", "\udfff", "\x00", "\t", "\n", '"', "\\", "{", "[", "}", "]", ",", ":", "\u00e9", "\U0001F600",
             "\uffff", "\\u0000", "\\ud800", "NaN", "Infinity", "-", "1e400", "9" * 5000, "null", "true", "\\x41")


def mutate_text(rng: random.Random, text: str) -> str:
    chars = list(text)
    for _ in range(rng.choice((1, 1, 2, 3, 5))):
        n = len(chars)
        at = rng.randint(0, n)
        op = rng.randrange(6)
        if op == 0:
            del chars[at:at + rng.randint(1, 10)]
        elif op == 1:
            chars[at:at] = list(rng.choice(TEXT_POOL))
        elif op == 2:
            del chars[at:]
        elif op == 3 and n:
            a = rng.randrange(n)
            chars[at:at] = chars[a:a + rng.randint(1, 200)]
        elif op == 4 and at < n:
            chars[at] = rng.choice(TEXT_POOL)
        else:
            chars[at:at] = list(nested_text(rng))
    return "".join(chars)


class CheckpointSeed:
    def __init__(self, data: bytes) -> None:
        self.data = data
        with zipfile.ZipFile(io.BytesIO(data)) as archive:
            self.members = [(name, archive.read(name)) for name in archive.namelist()]
        with np.load(io.BytesIO(data), allow_pickle=False) as npz:
            self.arrays = {k: npz[k] for k in npz.files}
        meta = self.arrays["meta"]
        # UTF-8 bytes since the checkpoints' compact format; numpy text before it
        self.meta_text = meta.tobytes().decode("utf-8") if meta.dtype == np.uint8 else str(meta)
        self.config_hash = json.loads(self.meta_text)["config_hash"]


def weird_array(rng: random.Random, like: np.ndarray) -> np.ndarray:
    r = rng.randrange(12)
    try:
        if r == 0:
            return like.astype(rng.choice((np.float32, np.float16, np.int8, np.uint64, np.bool_, np.complex128,
                                           "U3", "S3", object, np.int64, np.float64)))
        if r == 1:
            shape = rng.choice(((), (0,), (1,), like.shape + (1,), like.shape[::-1], (like.size,), (2, 2, 2), (0, 0)))
            return np.zeros(shape, like.dtype)
        if r == 2 and like.dtype.kind == "f" and like.size:
            out = like.copy()
            odd = rng.choice((math.nan, math.inf, -math.inf, -0.0, 1e308, -1e308, 5e-324))
            out.flat[rng.randrange(like.size)] = odd
            return out
        if r == 3 and like.dtype.kind in "fiu":
            return like * rng.choice((-1, 1e200, 0, 2, 1e-300)) if like.dtype.kind == "f" else like * -1
        if r == 4:
            return np.array(random_scalar(rng, json_like=True) if rng.random() < 0.7 else rng.choice((1, 1.0, "x")))
        if r == 5:
            return np.array(rng.choice(("text", b"bytes", "pointing.checkpoint", "pointing.mran", "")))
        if r == 6:
            return np.zeros(2, dtype=[("a", "<f8")])
        if r == 7:
            return np.array("2020-01-01", dtype="M8[D]")
        if r == 8:
            return np.array(rng.choice((2**63 - 1, -(2**63)))) if rng.random() < 0.5 else np.array(2**64 - 1, np.uint64)
        if r == 9 and like.ndim == 2:
            out = like.copy()
            if out.size:
                out[0, -1] += 1.0  # no longer symmetric
            return out if rng.random() < 0.5 else -like
        if r == 10 and like.ndim == 1:
            return like[: rng.randrange(like.size + 1)]
        if r == 10 and like.ndim == 2:
            return like[:-1, :-1] if rng.random() < 0.5 else like[:, :-1]
        return np.array([like, like]) if like.ndim < 3 else like
    except (TypeError, ValueError, OverflowError):
        return np.array(rng.choice((0, 0.5, "x")))


class CheckpointFuzz(Decoder):
    name = "checkpoint"
    typed = (ConfigError,)

    def setup(self, work: Path) -> None:
        from pointing.run import checkpoint

        super().setup(work)
        self.read = checkpoint.read
        with tarfile.open(OLD_RUN) as tar:
            old = tar.extractfile("checkpoint.npz").read()
        old_path = work / "old-checkpoint.npz"
        old_path.write_bytes(old)
        loaded = checkpoint.read(old_path)
        this_path = work / "this-checkpoint.npz"
        document = loaded.document.model_copy(update={"build": checkpoint.this_build()})
        checkpoint.write(this_path, document, loaded.map_arrays)
        self.seeds = [CheckpointSeed(old), CheckpointSeed(this_path.read_bytes())]
        self.path = work / "checkpoint.npz"

    def generate(self, rng: random.Random, i: int) -> Input:
        seed = rng.choice(self.seeds)
        raw, how = self.mutated(rng, seed)
        r = rng.random()
        expected = seed.config_hash if r < 0.3 else (rng.randbytes(32).hex() if r < 0.45 else None)
        return Input((raw, expected), coarse(how), raw, how)

    def mutated(self, rng: random.Random, seed: CheckpointSeed) -> tuple[bytes, str]:
        family = rng.randrange(16)
        members = list(seed.members)
        if family == 0:
            return mutate_bytes(rng, seed.data), "bytes of the archive"
        if family == 1:
            return mutate_bytes(rng, seed.data, start=max(0, len(seed.data) - 4000)), "bytes of the zip directory"
        if family == 2:
            return seed.data[:rng.randint(0, len(seed.data) - 1)], "truncated archive"
        if family == 3:
            i = rng.randrange(len(members))
            name, data = members[i]
            # a small member anywhere, a large one (meta, P) in its header and first bytes
            changed = mutate_bytes(rng, data) if len(data) < 4096 else mutate_bytes(rng, data[:256]) + data[256:]
            members[i] = (name, changed)
            return build_zip(members), f"bytes of .npy member {name} in a sound zip"
        if family == 4:
            i = rng.randrange(len(members))
            name, data = members[i]
            header, body = npy_parts(data)
            if rng.random() < 0.7:
                descr, order, shape = rng.choice(DESCRS), rng.choice(("False", "True", "'x'", "0")), rng.choice(SHAPES)
                header = f"{{'descr': {descr!r}, 'fortran_order': {order}, 'shape': {shape}, }}"
            else:
                header = mutate_text(rng, header)
            version = rng.choice(((1, 0), (1, 0), (2, 0), (3, 0), (9, 9)))
            if rng.random() < 0.3:
                body = body[:rng.randint(0, len(body))]
            members[i] = (name, npy_with_header(header, body, version))
            return build_zip(members), f".npy header of {name} rewritten"
        if family in (5, 6, 7):
            arrays = dict(seed.arrays)
            key = rng.choice([k for k in arrays if k != "meta"])
            how = self.change_arrays(rng, arrays, key)
            return self.archive(arrays), how
        meta = seed.meta_text
        if family in (8, 9, 10, 11):
            document = json.loads(meta)
            how = mutate_tree(rng, document, json_like=True)
            if rng.random() < 0.2:
                how += ", " + mutate_tree(rng, document, json_like=True)
            text = json.dumps(document, sort_keys=True)
            return self.archive(dict(seed.arrays, meta=np.array(text))), f"meta: {how}"
        if family in (12, 13):
            return self.archive(dict(seed.arrays, meta=np.array(mutate_text(rng, meta)))), "meta text mutated"
        if family == 14:
            document = json.loads(meta)
            spot = positions(document, rng)
            if spot is not None:
                spot[0][spot[1]] = "__SPLICE__"
            splice = rng.choice((nested_text(rng), "9" * rng.choice((400, 4300, 5000, 100_000)), "1e400", "-1e400",
                                 "NaN", "Infinity", '"\\ud800"', '"\\u0000"', '"' + "\t" + '"', "1.0e-400",
                                 "-0", "[" + ",".join(["0.5"] * 50_000) + "]", '{"a": 1, "a": 2}'))
            text = json.dumps(document, sort_keys=True).replace('"__SPLICE__"', splice, 1)
            return self.archive(dict(seed.arrays, meta=np.array(text))), "meta: odd JSON spliced in"
        head = '{"format":"pointing.checkpoint","version":'
        documents = ("[]", "null", "1", '"x"', "", head + "2}", head + "1}", head + "1.0}", head + "true}",
                     head + "1e400}", head + "9" * 5000 + "}")
        variants = (lambda: np.array(meta.encode("utf-8")), lambda: np.array([meta]), lambda: np.array(1),
                    lambda: np.array(meta, dtype=object), lambda: np.array(rng.choice(documents)))
        return self.archive(dict(seed.arrays, meta=rng.choice(variants)())), "meta of another type or document"

    def change_arrays(self, rng: random.Random, arrays: dict[str, np.ndarray], key: str) -> str:
        r = rng.random()
        if r < 0.55:
            arrays[key] = weird_array(rng, arrays[key])
            return f"array {key} of another dtype, shape or content"
        if r < 0.7:
            del arrays[key]
            return f"array {key} removed"
        if r < 0.85:
            arrays[rng.choice(ODD_NAMES)] = weird_array(rng, arrays[key]) if rng.random() < 0.5 else arrays[key]
            return "array added under an odd name"
        if r < 0.95:
            arrays[rng.choice(ODD_NAMES)] = arrays.pop(key)
            return f"array {key} renamed"
        # one unit fewer, consistently: still a valid map
        m, d = int(arrays["map.mran.n_outputs"]), int(arrays["map.mran.n_inputs"])
        theta = arrays["map.mran.theta"]
        n = theta.size - (m + d + 1)
        if n >= m and m:
            arrays["map.mran.theta"] = theta[:n]
            arrays["map.mran.P"] = arrays["map.mran.P"][:n, :n]
            arrays["map.mran.prune_counts"] = arrays["map.mran.prune_counts"][:-1]
        return "the map one unit smaller, consistently"

    def archive(self, arrays: dict[str, np.ndarray]) -> bytes:
        return build_zip([(f"{k}.npy", npy_bytes(v)) for k, v in arrays.items()])

    def run(self, item: Input) -> str:
        raw, expected = item.payload
        self.path.write_bytes(raw)
        self.read(self.path, expected_config_hash=expected)
        return "accepted"


