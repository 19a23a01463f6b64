"""The bad-input corpus: broken NPZ, CSV, TOML and estimate files, hostile plugins and bad CLI flags.

Each :class:`Case` is one ``iocbench`` command run in a directory holding the good files of
:func:`good_files` plus the case's own files. ``tests/test_bad_inputs.py`` checks for every case: the
exit status, one line on stderr naming the culprit, no traceback, and no file created or changed.
Cases are generated where that is natural (every required NPZ key removed, every numeric flag given
nan / inf / -1 / a huge value, every required estimate field removed).
"""

from __future__ import annotations

import io
import json
import zipfile
from dataclasses import dataclass, field
from functools import cache
from pathlib import Path

import numpy as np

PLUGINS = Path(__file__).resolve().parent / "plugins"


@dataclass
class Case:
    id: str
    argv: list[str]
    culprit: tuple[str, ...]  # each must appear in the one error line
    files: dict[str, bytes] = field(default_factory=dict)
    code: int = 2


# ---- the good files every case starts from ----------------------------------------------------
@cache
def good() -> dict:
    """Arrays of a valid sys1 demonstration file, a valid CSV text and a valid estimate dict."""
    from iocbench.core.demofiles import save_csv
    from iocbench.core.generate import generate_demos
    from iocbench.core.problem import Problem
    from iocbench.estimate import to_dict
    from iocbench.plugins import get_profile, get_system, method_class

    system = get_system("sys1")
    demos = generate_demos(system, get_profile("theta_m1"), 0.1, 12, 3, 0)
    val = generate_demos(system, get_profile("theta_m1"), 0.1, 12, 2, 1)
    arrays = {
        "x": demos.x,
        "u": demos.u,
        "t": demos.t,
        "state_names": np.array(demos.state_names),
        "input_names": np.array(demos.input_names),
        "Ts": np.array(0.1),
        "theta": demos.theta,
        "weight_names": np.array(demos.weight_names),
    }
    method = method_class("spioc")().fit(Problem.build(system, demos, val))
    import tempfile

    with tempfile.TemporaryDirectory() as d:
        csv_text = save_csv(demos, Path(d) / "g.csv").read_text()
    return {"arrays": arrays, "csv": csv_text, "estimate": to_dict(method)}


def npz_bytes(arrays: dict) -> bytes:
    buf = io.BytesIO()
    np.savez(buf, **arrays)
    return buf.getvalue()


def good_files() -> dict[str, bytes]:
    g = good()
    return {
        "train.npz": npz_bytes(g["arrays"]),
        "train.csv": g["csv"].encode(),
        "est.json": json.dumps(g["estimate"]).encode(),
        "evil.py": b"open('PWNED', 'w').write('imported')\n",  # creates a file if ever imported
    }


# ---- NPZ ----------------------------------------------------------------------------------------
def _npz(**changes) -> bytes:
    arrays = dict(good()["arrays"])
    for k, v in changes.items():
        if v is None:
            arrays.pop(k)
        else:
            arrays[k] = v
    return npz_bytes(arrays)


def _huge_header_npz() -> bytes:
    """An NPZ whose x.npy header claims a (2^20, 2^20, 30) float64 array (240 TiB), with 8 bytes of data."""
    arrays = dict(good()["arrays"])
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for k, v in arrays.items():
            if k == "x":
                b = io.BytesIO()
                np.lib.format.write_array_header_1_0(
                    b, {"descr": "<f8", "fortran_order": False, "shape": (2**20, 2**20, 30)}
                )
                zf.writestr("x.npy", b.getvalue() + b"\0" * 8)
            else:
                b = io.BytesIO()
                np.save(b, v)
                zf.writestr(f"{k}.npy", b.getvalue())
    return buf.getvalue()


def _truncated_npz() -> bytes:
    """x.npy claims its true shape but holds only half of the data."""
    arrays = dict(good()["arrays"])
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as zf:
        for k, v in arrays.items():
            b = io.BytesIO()
            np.save(b, v)
            data = b.getvalue()
            zf.writestr(f"{k}.npy", data[: len(data) // 2] if k == "x" else data)
    return buf.getvalue()


def npz_cases() -> list[Case]:
    g = good()["arrays"]
    x, u, t = g["x"], g["u"], g["t"]
    fit = ["fit", "--method", "spioc", "--system", "sys1", "--data", "bad.npz", "--out", "out.json"]
    variants: dict[str, tuple[bytes, tuple]] = {}
    for key in ("x", "u", "t", "state_names", "input_names", "Ts"):
        variants[f"missing-{key}"] = (_npz(**{key: None}), (repr(key), "missing"))
    for key in ("theta", "weight_names"):
        variants[f"only-one-of-theta-{key}"] = (_npz(**{key: None}), ("theta and weight_names",))
    for key, arr in (("x", x), ("u", u), ("t", t)):
        variants[f"{key}-strings"] = (_npz(**{key: arr.astype(str)}), (repr(key), "dtype"))
        variants[f"{key}-ndim"] = (_npz(**{key: arr.reshape(-1)}), (repr(key), "dimensions"))
        bad = arr.copy()
        bad.flat[1] = np.nan
        variants[f"{key}-nan"] = (_npz(**{key: bad}), (repr(key),))
        bad = arr.copy()
        bad.flat[2] = np.inf
        variants[f"{key}-inf"] = (_npz(**{key: bad}), (repr(key),))
    variants["x-one-demo-short"] = (_npz(x=x[:, :-2]), ("'x'", "shape"))
    variants["u-wrong-m"] = (_npz(u=u[:, :, :2]), ("'u'", "shape"))
    variants["t-wrong-length"] = (_npz(t=t[:, :-1]), ("'t'", "shape"))
    variants["t-decreasing"] = (_npz(t=t[:, ::-1].copy()), ("'t'", "increasing"))
    variants["t-steps-vs-Ts"] = (_npz(Ts=np.array(0.2)), ("'t'", "Ts"))
    for name, ts in (("zero", 0.0), ("neg", -1.0), ("nan", np.nan), ("inf", np.inf)):
        variants[f"Ts-{name}"] = (_npz(Ts=np.array(ts)), ("'Ts'",))
    variants["Ts-vector"] = (_npz(Ts=np.array([0.1, 0.1])), ("'Ts'", "scalar"))
    variants["Ts-string"] = (_npz(Ts=np.array("0.1")), ("'Ts'", "dtype"))
    variants["state-names-numbers"] = (_npz(state_names=np.arange(6)), ("'state_names'",))
    variants["state-names-duplicate"] = (_npz(state_names=np.array(["a"] * 6)), ("'state_names'", "duplicate"))
    variants["state-names-empty-string"] = (_npz(state_names=np.array(["", *g["state_names"][1:]])), ("state_names",))
    variants["state-names-2d"] = (_npz(state_names=g["state_names"].reshape(2, 3)), ("'state_names'", "1-D"))
    variants["input-names-mismatch-system"] = (
        _npz(input_names=np.array(["a", "b", "c"])),
        ("'input_names'", "sys1"),
    )
    variants["weight-names-mismatch-system"] = (
        _npz(weight_names=np.array([f"w{i}" for i in range(g["theta"].shape[2])])),
        ("'weight_names'", "sys1"),
    )
    variants["theta-wrong-shape"] = (_npz(theta=g["theta"][:, :-1]), ("'theta'", "shape"))
    bad = g["theta"].copy()
    bad[0, 0, 0] = np.nan
    variants["theta-nan"] = (_npz(theta=bad), ("'theta'", "non-finite"))
    variants["extra-key"] = (_npz(extra=np.zeros(2)), ("'extra'", "unexpected"))
    variants["object-array"] = (_npz(x=np.array([object()] * 3, dtype=object)), ("'x'",))
    variants["zero-demos"] = (_npz(x=x[:0], u=u[:0], t=t[:0], theta=g["theta"][:0]), ("'x'", "zero"))
    variants["N-equals-1"] = (
        _npz(x=x[:, :2], u=u[:, :1], t=t[:, :2], theta=g["theta"][:, :1]),
        ("--data", "N=1", "N >= 2"),
    )
    variants["header-claims-240-TiB"] = (_huge_header_npz(), ("'x'", "exceeding the limit"))
    variants["truncated-member"] = (_truncated_npz(), ("'x'",))
    buf = io.BytesIO()
    np.save(buf, x)
    variants["bare-npy"] = (buf.getvalue(), ("bad.npz", "single .npy"))
    variants["garbage"] = (b"\x00\x01garbage" * 10, ("bad.npz", "NPZ"))
    variants["empty-file"] = (b"", ("bad.npz", "empty"))
    zb = io.BytesIO()
    with zipfile.ZipFile(zb, "w") as zf:
        zf.writestr("x.npy", b"this is not npy data")
    variants["zip-of-junk"] = (zb.getvalue(), ("bad.npz",))
    cases = [Case(f"npz-{k}", fit, ("bad.npz", *c), {"bad.npz": b}) for k, (b, c) in variants.items()]
    cases.append(Case("npz-convert-garbage", ["convert", "bad.npz", "out.csv"], ("bad.npz",), {"bad.npz": b"junk"}))
    cases.append(
        Case(
            "npz-score-data-nan",
            ["score", "--estimate", "est.json", "--data", "bad.npz"],
            ("bad.npz", "'x'"),
            {"bad.npz": variants["x-nan"][0]},
        )
    )
    cases.append(Case("npz-data-missing", fit[:-4] + ["--data", "nosuch.npz", "--out", "o.json"], ("nosuch.npz",)))
    cases.append(
        Case(
            "npz-data-is-directory",
            fit[:-4] + ["--data", "adir.npz", "--out", "o.json"],
            ("adir.npz",),
            {"adir.npz": None},
        )
    )
    return cases


# ---- CSV ----------------------------------------------------------------------------------------
def csv_cases() -> list[Case]:
    text = good()["csv"]
    lines = text.splitlines()
    header, body = lines[0], lines[1:]
    fit = ["fit", "--method", "spioc", "--system", "sys1", "--data", "bad.csv", "--out", "out.json"]
    conv = ["convert", "bad.csv", "out.npz"]

    def csv(rows):
        return ("\n".join(rows) + "\n").encode()

    cols = header.split(",")
    first = body[0].split(",")
    v = {
        "header-not-demo-k-t": (csv(["a,b,c" + header[len("demo,k,t") :], *body]), ("'header'",)),
        "duplicate-column": (csv([",".join([*cols[:-1], cols[3]]), *body]), ("'header'", "duplicate")),
        "empty-column-name": (csv([",".join([*cols[:-1], ""]), *body]), ("'header'",)),
        "no-rows": (csv([header]), ("'demo'", "zero")),
        "empty": (b"", ("bad.csv", "empty")),
        "demo-not-int": (csv([header, ",".join(["x", *first[1:]]), *body[1:]]), ("'demo'", "'x'")),
        "k-not-int": (csv([header, ",".join([first[0], "zero", *first[2:]]), *body[1:]]), ("'k'",)),
        "k-gap": (csv([header, body[0], *body[2:]]), ("'k'",)),
        "value-not-number": (csv([header, ",".join([*first[:4], "abc", *first[5:]]), *body[1:]]), ("abc",)),
        "value-nan": (csv([header, ",".join([*first[:4], "nan", *first[5:]]), *body[1:]]), ("nan", "not finite")),
        "value-inf": (csv([header, ",".join([*first[:4], "inf", *first[5:]]), *body[1:]]), ("inf", "not finite")),
        "too-few-fields": (csv([header, ",".join(first[:-1]), *body[1:]]), ("'row'", "fields")),
        "ragged-demos": (csv([header, *body[:-1]]), ("'k'",)),
        "single-row-demo": (csv([header, body[0]]), ("'k'", "single row")),
        "not-contiguous": (csv([header, *body[:3], *body[13:16], *body[3:13], *body[16:]]), ("'demo'",)),
        "invalid-utf8": (b"demo,k,t\xff\xfe\n", ("bad.csv",)),
        "nul-byte": (csv([header, body[0] + "\0", *body[1:]]), ("bad.csv",)),
        "input-on-last-row": (
            csv([header, *[r if i != 12 else r + "1.0" for i, r in enumerate(body)]]),
            ("bad.csv",),
        ),
        "names-mismatch-system": (csv([header.replace("x1", "q1"), *body]), ("'header'", "sys1")),
        "t-not-increasing": (
            csv([header, *[",".join([*r.split(",")[:2], "0.0", *r.split(",")[3:]]) for r in body]]),
            ("'t'",),
        ),
    }
    cases = [Case(f"csv-fit-{k}", fit, ("bad.csv", *c), {"bad.csv": b}) for k, (b, c) in v.items()]
    for k in ("header-not-demo-k-t", "value-nan", "invalid-utf8"):
        b, c = v[k]
        cases.append(Case(f"csv-convert-{k}", conv, ("bad.csv", *c), {"bad.csv": b}))
    cases.append(Case("csv-convert-Ts-in-npz", ["convert", "train.npz", "o.csv", "--Ts", "0.1"], ("train.npz", "'Ts'")))
    return cases


# ---- TOML study files -----------------------------------------------------------------------
BASE_STUDY = {
    "name": '"s"',
    "systems": '["spring1"]',
    "profiles": '["constant"]',
    "Ts": "0.1",
    "N": "10",
    "D_train": "2",
    "D_val": "1",
    "D_test": "1",
    "methods": '["spioc"]',
}


def study_text(**changes) -> bytes:
    keys = {**BASE_STUDY, **changes}
    return "".join(f"{k} = {v}\n" for k, v in keys.items() if v is not None).encode()


def toml_cases() -> list[Case]:
    dry = ["run", "study.toml", "--dry-run", "--results", "runs"]
    v: dict[str, tuple[bytes, tuple]] = {
        "invalid-utf8": (b'name = "s\xff"\n', ("study.toml", "UTF-8")),
        "not-toml": (b"name = = 1\n", ("study.toml", "TOML")),
        "name-missing": (study_text(name=None), ("'name'",)),
        "name-slash": (study_text(name='"../x"'), ("'name'", "../x")),
        "mode-bad": (study_text(mode='"random"'), ("'mode'", "random")),
        "methods-missing": (study_text(methods=None), ("'methods'",)),
        "methods-empty": (study_text(methods="[]"), ("'methods'",)),
        "unknown-key": (study_text(colour='"red"'), ("colour",)),
        "N-empty-list": (study_text(N="[]"), ("'N'", "empty")),
        "base-in-grid-mode": (study_text() + b"[base]\nN = 10\n", ("'base'",)),
        "evaluate-bad-key": (study_text(evaluate="{ D = [1] }"), ("evaluate",)),
        "unknown-system": (study_text(systems='["nosuch"]'), ("'systems'", "nosuch")),
        "unknown-profile": (study_text(profiles='["nosuch"]'), ("'profiles'", "nosuch")),
        "unknown-method": (study_text(methods='["nosuch"]'), ("nosuch",)),
        "missing-plugin-file": (study_text(methods='["nofile.py:X"]'), ("nofile.py",)),
        "plugin-no-such-class": (
            study_text(methods=f'["{PLUGINS / "misbehave.py"}:NoSuchClass"]'),
            ("NoSuchClass",),
        ),
        "method-unknown-parameter": (study_text(methods=None) + b'[[methods]]\nname = "ttd-ioc"\nfoo = 1\n', ("foo",)),
        "ttd-E-1e9": (
            study_text(methods=None) + b'[[methods]]\nname = "ttd-ioc"\nE = 1000000000\n',
            ("E=1000000000", "limit"),
        ),
        "ttd-starts-explode": (
            study_text(methods=None) + b'[[methods]]\nname = "ttd-ioc"\nE = 12\nomega_s = 0.01\n',
            ("frequency starts", "limit"),
        ),
        "sliding-window-huge": (
            study_text(methods=None) + b'[[methods]]\nname = "sliding-window-kf"\nwindow = 10000000\n',
            ("window=10000000", "[1, 100000]"),
        ),
        "grid-too-big": (
            study_text(N="[" + ",".join(str(n) for n in range(2, 1002)) + "]", seeds="2000"),
            ("limit",),
        ),
    }
    for key, values in {
        "Ts": ["0", "-1.0", "nan", "inf", "1e300", '"fast"'],
        "N": ["1", "0", "1000000000", "2.5", '"ten"'],
        "D_train": ["0", "-1", "1000000000", "true"],
        "D_test": ["0", "100000000000"],
        "noise": ["-1.0", "inf", "nan", "1e300"],
        "seeds": ["0", "-1", "1000000000", "[-1]", "[1, 1]", '"a"', "[18446744073709551615]", "[]"],
    }.items():
        for value in values:
            culprit = (f"'{key}'",) if key != "seeds" else ("'seeds'",)
            v[f"{key}={value}"] = (study_text(**{key: value}), culprit)
    cases = [Case(f"toml-{k}", dry, ("study.toml", *c), {"study.toml": b}) for k, (b, c) in v.items()]
    cases.append(
        Case(
            "toml-plugin-raises-on-import",
            dry,
            ("study.toml", "raising.py", "plugin import fails"),
            {"study.toml": study_text(methods='["raising.py:M"]'), "raising.py": RAISING},
        )
    )
    cases.append(
        Case(
            "toml-system-plugin-evil-not-a-system",
            dry,
            ("study.toml", "evil.py"),
            {"study.toml": study_text(systems='["evil.py:Evil"]')},
        )
    )
    for k in ("invalid-utf8", "not-toml", "N=1", "Ts=nan"):
        b, c = v[k]
        cases.append(Case(f"toml-results-{k}", ["results", "study.toml", "--results", "runs"], c, {"study.toml": b}))
    cases.append(
        Case(
            "toml-results-csv-missing-dir",
            ["results", "tiny", "--results", "runs", "--csv", "nodir/x.csv"],
            ("--csv", "nodir"),
        )
    )
    return cases


# ---- estimate JSON ------------------------------------------------------------------------------
def _est(**changes) -> bytes:
    d = json.loads(json.dumps(good()["estimate"]))
    for k, val in changes.items():
        if val is None:
            d.pop(k)
        else:
            d[k] = val
    return json.dumps(d).encode()


def estimate_cases() -> list[Case]:
    e = good()["estimate"]
    score = ["score", "--estimate", "bad.json", "--data", "train.npz"]
    v: dict[str, tuple[bytes, tuple]] = {
        "exploit-subprocess-run": (
            _est(method="subprocess:run", method_class="subprocess:run", parameters={"args": ["touch", "X"]}),
            ("subprocess:run", "refusing"),
        ),
        "exploit-os-system": (
            _est(system={"class": "os.system", "name": "touch X", "class_spec": "os:system"}),
            ("bad.json", "touch X"),
        ),
        "method-class-dotted": (_est(method="x", method_class="os.path:join"), ("os.path:join", "refusing")),
        "method-class-evil-file": (
            _est(method="x", method_class="evil.py:Evil"),
            ("'method_class'", "evil.py:Evil", "not importing it without --allow-path-plugins"),
        ),
        "system-class-evil-file": (
            _est(system={**e["system"], "name": "x", "class_spec": "evil.py:Evil"}),
            ("'system.class_spec'", "evil.py:Evil", "not importing it without --allow-path-plugins"),
        ),
        "method-class-missing-file": (_est(method="x", method_class="nofile.py:X"), ("nofile.py:X",)),
        "not-json": (b"{not json", ("bad.json",)),
        "a-list": (b"[1, 2]", ("bad.json", "not an iocbench estimate")),
        "wrong-format": (_est(format="other/1"), ("bad.json", "other/1")),
        "theta-nan": (_est(theta=[[float("nan")] * len(e["theta"][0])] * len(e["theta"])), ("bad.json", "NaN")),
        "model-infinity": (_est(model={"const": [float("inf")] * 9}), ("bad.json", "Infinity")),
        "theta-shape": (_est(theta=e["theta"][:-1]), ("bad.json", "'theta'", "shape")),
        "theta-strings": (_est(theta=[["a"]]), ("bad.json",)),
        "parameters-not-object": (_est(parameters=[1]), ("bad.json", "'parameters'")),
        "unknown-parameter": (_est(parameters={"nosuch": 1}), ("bad.json", "nosuch")),
        "normalization-junk": (_est(normalization={"a": 1}), ("bad.json",)),
        "system-not-object": (_est(system="sys1"), ("bad.json", "'system'")),
        "system-parameters-junk": (_est(system={**e["system"], "parameters": 5}), ("bad.json", "system.parameters")),
        "weight-names-mismatch": (_est(weight_names=[f"w{i}" for i in range(len(e["weight_names"]))]), ("weights",)),
        "deeply-nested": (b'{"format": ' + b"[" * 100000 + b"]" * 100000 + b"}", ("bad.json",)),
        "invalid-utf8": (b'{"format": "\xff"}', ("bad.json",)),
        "empty": (b"", ("bad.json",)),
    }
    for key in ("method", "parameters", "system", "weight_names", "normalization", "t", "theta", "model"):
        v[f"missing-{key}"] = (_est(**{key: None}), ("bad.json", key))
    cases = [Case(f"est-{k}", score, c, {"bad.json": b}) for k, (b, c) in v.items()]
    allowed = [*score, "--allow-path-plugins"]  # the file is read as a syntax tree first: none of it runs
    for name, kind, changes in (
        ("method_class", "Method", lambda spec: {"method": "x", "method_class": spec}),
        ("system.class_spec", "System", lambda spec: {"system": {**e["system"], "name": "x", "class_spec": spec}}),
    ):
        short = name.split(".")[-1].replace("_", "-")
        for k, spec, files, culprit in (
            ("no-class", "evil.py:Evil", {}, "defines no top-level class 'Evil'"),
            ("not-subclass", "notsub.py:Evil", {"notsub.py": NOT_SUBCLASS}, f"not a subclass of iocbench's {kind}"),
            ("fake-base", "fakebase.py:Evil", {"fakebase.py": FAKE_BASE}, f"not a subclass of iocbench's {kind}"),
            ("syntax-error", "syntax.py:Evil", {"syntax.py": b"class Evil(:\n"}, "not valid Python source"),
            ("missing-file", "nofile.py:Evil", {}, "cannot read"),
        ):
            files = {**files, "bad.json": _est(**changes(spec))}
            cases.append(Case(f"est-allowed-{short}-{k}", allowed, (f"{name!r}", spec, culprit), files))
    cases.append(Case("est-missing-file", ["score", "--estimate", "nosuch.json", "--data", "train.npz"], ("nosuch",)))
    return cases


# ---- plugins named on the command line --------------------------------------------------------
#: Python files that create a file when imported and do not subclass the contract (by their syntax tree)
NOT_SUBCLASS = b"open('PWNED', 'w').write('imported')\n\n\nclass Evil(dict):\n    name = 'x'\n"
FAKE_BASE = (
    b"open('PWNED', 'w').write('imported')\nfrom os import Method\nSystem = dict\n\n\n"
    b"class Evil(Method, System):\n    pass\n"
)
RAISING = b"raise RuntimeError('plugin import fails')\n\n\nclass M(object):\n    pass\n\n\ndef f(t):\n    return t\n"


def plugin_cases() -> list[Case]:
    demos = ["demos", "--N", "5", "--count", "1", "--out", "o.npz"]
    raising = RAISING
    syntax = b"def broken(:\n"
    notsys = b"class NotASystem:\n    name = 'x'\n"
    v = {
        "system-file-missing": (["--system", "nofile.py:X"], {}, ("nofile.py",)),
        "system-raises-on-import": (["--system", "raising.py:X"], {"raising.py": raising}, ("raising.py", "fails")),
        "system-syntax-error": (["--system", "syntax.py:X"], {"syntax.py": syntax}, ("syntax.py", "SyntaxError")),
        "system-not-a-system": (["--system", "notsys.py:NotASystem"], {"notsys.py": notsys}, ("NotASystem",)),
        "system-no-such-attr": (["--system", "notsys.py:Other"], {"notsys.py": notsys}, ("Other",)),
        "system-dotted-not-a-system": (["--system", "os.path:join"], {}, ("os.path:join",)),
        "system-unknown-module": (["--system", "no_such_module_xyz:X"], {}, ("no_such_module_xyz",)),
        "system-unknown-name": (["--system", "nosuch"], {}, ("nosuch",)),
        "profile-unknown": (["--system", "sys1", "--profile", "nosuch"], {}, ("nosuch",)),
        "profile-raises": (["--system", "sys1", "--profile", "raising.py:f"], {"raising.py": raising}, ("raising.py",)),
    }
    cases = [Case(f"plugin-demos-{k}", [*demos, *a], c, f) for k, (a, f, c) in v.items()]
    fit = ["fit", "--system", "sys1", "--data", "train.npz", "--out", "o.json"]
    for k, (spec, files, culprit) in {
        "method-unknown": ("nosuch", {}, ("nosuch",)),
        "method-file-missing": ("nofile.py:M", {}, ("nofile.py",)),
        "method-raises-on-import": ("raising.py:M", {"raising.py": raising}, ("raising.py",)),
        "method-not-a-method": ("notsys.py:NotASystem", {"notsys.py": notsys}, ("NotASystem",)),
        "method-dotted-function": ("subprocess:run", {}, ("subprocess:run",)),
    }.items():
        cases.append(Case(f"plugin-fit-{k}", [*fit, "--method", spec], culprit, files))
    return cases


#: faulty plugins (the user's own code): each must end in one line, never a traceback
HOSTILE_PLUGINS = b"""import sys

import numpy as np

from iocbench.method import Method
from iocbench.system import System


class _Const(Method):
    parameters = {}

    def fit(self, problem):
        self.const_ = np.full(problem.system.q, problem.normalization.value)
        return self._finish(problem, 0.0, objective=0.0)

    def theta(self, t):
        return np.tile(self.const_, (np.asarray(t).size, 1))

    def get_state(self):
        return {"const": self.const_.tolist()}

    def set_state(self, state):
        self.const_ = np.asarray(state["const"], float)


class Exits(_Const):
    name = "exits"

    def fit(self, problem):
        sys.exit(0)


class ThetaList(_Const):  # theta(t) returns nested lists: theta_ (set by the base class) is not JSON-able
    name = "theta-list"

    def theta(self, t):
        return super().theta(t).tolist()


class NotJSONState(_Const):
    name = "not-json-state"

    def get_state(self):
        return {"const": set(self.const_.tolist())}


class SetStateRaises(_Const):
    name = "set-state-raises"

    def set_state(self, state):
        raise RuntimeError("cannot restore")


class WrongThetaShape(_Const):
    name = "wrong-theta-shape"

    def theta(self, t):
        return np.zeros((np.asarray(t).size + 1, 1))


class TypeErrorInFit(_Const):
    name = "type-error-in-fit"

    def fit(self, problem):
        return None + 1


class NoneDynamics(System):
    name = "none-dynamics"
    state_names, state_units, input_names, input_units = ("x",), ("m",), ("u",), ("N",)
    x0_low, x0_high = (-1.0,), (1.0,)
    weights = {"x": 1.0, "u": 1.0}
    varying = "u"

    def dynamics(self, x, u):
        return None


class NaNStart(NoneDynamics):
    name = "nan-start"
    x0_low = (float("nan"),)

    def dynamics(self, x, u):
        return -x + u


class RaisingDynamics(NoneDynamics):
    name = "raising-dynamics"

    def dynamics(self, x, u):
        raise KeyError("no such parameter")


class NoWeights(NaNStart):
    name = "no-weights"
    x0_low = (-1.0,)
    weights = {}


def raising_profile(t):
    raise ZeroDivisionError("division by zero")


def no_argument_profile():
    return 1.0


def nan_profile(t):
    return t * float("nan")
"""


def hostile_plugin_cases() -> list[Case]:
    files = {"hostile.py": HOSTILE_PLUGINS}
    fit = ["fit", "--system", "sys1", "--data", "train.npz", "--out", "o.json", "--method"]
    cases = []
    for cls, culprit in (
        ("Exits", ("'exits'", "sys.exit(0)", "no estimate written")),
        ("ThetaList", ("'theta-list'", "not strict JSON", "no estimate written")),
        ("NotJSONState", ("'not-json-state'", "not strict JSON", "set", "no estimate written")),
        ("SetStateRaises", ("does not read back", "RuntimeError", "cannot restore", "no estimate written")),
        ("WrongThetaShape", ("'theta' has shape (13, 1), expected (12, 9)", "no estimate written")),
        ("TypeErrorInFit", ("'type-error-in-fit' failed", "TypeError")),
    ):
        cases.append(Case(f"plugin-fit-hostile-{cls}", [*fit, f"hostile.py:{cls}"], culprit, files, code=1))
    demos = ["demos", "--N", "5", "--count", "1", "--out", "o.npz"]
    for cls, culprit in (
        ("NoneDynamics", ("'none-dynamics'", "returned NoneType", "CasADi expression")),
        ("NaNStart", ("'nan-start'", "x0_low/x0_high", "finite")),
        ("RaisingDynamics", ("'raising-dynamics'", "dynamics fail", "KeyError")),
        ("NoWeights", ("'no-weights'", "no true weight for ['x', 'u']")),
    ):
        cases.append(Case(f"plugin-demos-hostile-{cls}", [*demos, "--system", f"hostile.py:{cls}"], culprit, files))
    for fn, culprit in (
        ("raising_profile", ("'raising_profile' failed", "ZeroDivisionError")),
        ("no_argument_profile", ("'no_argument_profile' failed", "TypeError", "array of times")),
        ("nan_profile", ("'nan_profile'", "non-finite")),
    ):
        argv = [*demos, "--system", "sys1", "--profile", f"hostile.py:{fn}"]
        cases.append(Case(f"plugin-demos-hostile-{fn}", argv, culprit, files))
    return cases


# ---- CLI flags ----------------------------------------------------------------------------------
BAD_NUMBERS = ("nan", "inf", "-1", "1e300")


def flag_cases() -> list[Case]:
    cases = []
    demos = ["demos", "--system", "sys1", "--out", "o.npz"]
    for flag, extra in (("--Ts", ("0",)), ("--noise", ()), ("--N", ("1", "0", "1000000000", "2.5", "abc"))):
        for value in (*BAD_NUMBERS, *extra):
            cases.append(
                Case(f"flag-demos{flag}={value}", [*demos, flag, value], (flag, value if value != "1e300" else ""))
            )
    for flag, extra in (("--count", ("0", "1000000000")), ("--seed", ("-5", str(2**64)))):
        for value in ("-1", "abc", "1.5", *extra):
            cases.append(Case(f"flag-demos{flag}={value}", [*demos, flag, value], (flag,)))
    cases.append(Case("flag-demos-count-times-N", [*demos, "--count", "100000", "--N", "100000"], ("--count", "limit")))
    cases.append(Case("flag-demos-param-nan", [*demos, "--param", "k1=nan"], ("--param", "k1=nan")))
    cases.append(Case("flag-demos-param-inf", [*demos, "--param", "k1=inf"], ("--param", "k1=inf")))
    cases.append(Case("flag-demos-param-no-eq", [*demos, "--param", "k1"], ("--param", "k1")))
    cases.append(Case("flag-demos-out-suffix", ["demos", "--system", "sys1", "--out", "o.txt"], ("o.txt",)))
    out_dir = ("directory",)
    cases.append(Case("flag-demos-out-is-dir", [*demos[:-1], "d.npz"], ("d.npz", *out_dir), {"d.npz": None}))
    conv = ["convert", "train.npz", "d.csv"]
    cases.append(Case("flag-convert-out-is-dir", conv, ("d.csv", *out_dir), {"d.csv": None}))
    cases.append(Case("flag-demos-out-no-dir", ["demos", "--system", "sys1", "--out", "nodir/o.npz"], ("nodir",)))
    fit = ["fit", "--system", "sys1", "--data", "train.npz", "--out", "o.json"]
    for method, key, values in (
        ("ttd-ioc", "E", ("nan", "Infinity", "-1", "0", "1000000000", "1e9", '"two"', "65")),
        ("ttd-ioc", "omega_s", ("-1", "NaN")),
        ("ttd-ioc", "beta_i", ("-0.1", "NaN")),
        ("ttd-ioc", "max_iter", ("0", "100000000000")),
        ("sliding-window-kf", "window", ("0", "-1", "100000000000", "2.5")),
        ("spioc", "nosuch", ("1",)),
    ):
        for value in values:
            cases.append(
                Case(
                    f"flag-fit-{method}-{key}={value}", [*fit, "--method", method, "--param", f"{key}={value}"], (key,)
                )
            )
    cases.append(
        Case(
            "flag-fit-ttd-starts",
            [*fit, "--method", "ttd-ioc", "--param", "E=12", "--param", "omega_s=0.01"],
            ("frequency starts", "limit"),
        )
    )
    base = ["fit", "--method", "spioc", "--system", "sys1", "--data", "train.npz"]
    cases += [
        Case("flag-fit-out-suffix", [*base, "--out", "o.txt"], ("--out", "o.txt")),
        Case("flag-fit-out-no-dir", [*base, "--out", "nodir/o.json"], ("--out", "nodir")),
        Case("flag-fit-out-is-dir", [*base, "--out", "adir.json"], ("--out", "adir.json"), {"adir.json": None}),
        Case("flag-fit-normalize-junk", [*base, "--out", "o.json", "--normalize", "junk"], ("junk",)),
        Case("flag-fit-normalize-unknown", [*base, "--out", "o.json", "--normalize", "zz=1"], ("zz",)),
        Case("flag-fit-val-missing", [*base, "--out", "o.json", "--val", "nosuch.npz"], ("nosuch.npz",)),
        Case(
            "flag-fit-system-param",
            [*base, "--out", "o.json", "--system-param", "k1=abc"],
            ("--system-param", "k1=abc"),
        ),
        Case("flag-convert-out-suffix", ["convert", "train.npz", "o.txt"], ("o.txt",)),
        Case("flag-convert-Ts-nan", ["convert", "train.csv", "o.npz", "--Ts", "nan"], ("--Ts", "nan")),
        Case("flag-convert-Ts-neg", ["convert", "train.csv", "o.npz", "--Ts", "-1"], ("--Ts",)),
    ]
    run = ["run", "tiny", "--results", "runs"]
    for flag, values in (("--workers", ("-1", "100000", "abc")), ("--cell-timeout", ("0", "-1", "nan", "inf"))):
        for value in values:
            cases.append(Case(f"flag-run{flag}={value}", [*run, flag, value], (flag,)))
    cases.append(Case("flag-run-unknown-study", ["run", "nosuch_study", "--dry-run"], ("nosuch_study",)))
    cases.append(Case("flag-run-workers-and-scheduler", [*run, "--workers", "1", "--scheduler", "x"], ("--scheduler",)))
    for value in ("nan", "-1"):
        cases.append(
            Case(f"flag-reproduce-cell-timeout={value}", ["reproduce", "--cell-timeout", value], ("--cell-timeout",))
        )
    cases.append(Case("flag-report-out-suffix", ["report", "--out", "r.txt"], ("--out", "r.txt")))
    cases.append(Case("flag-report-out-under-file", ["report", "--out", "train.npz/r.html"], ("--out", "train.npz")))
    cases.append(Case("flag-unknown-command", ["nosuch-command"], ("nosuch-command",)))
    cases.append(Case("flag-unknown-option", ["systems", "--nosuch"], ("--nosuch",)))
    return cases


def more_flag_cases() -> list[Case]:
    """Values that once overflowed, were silently accepted or silently overridden."""
    demos = ["demos", "--system", "spring1", "--out", "o.npz"]
    fit = ["fit", "--system", "sys1", "--data", "train.npz", "--out", "o.json"]
    ttd = [*fit, "--method", "ttd-ioc", "--param"]
    cases = [
        Case("flag-fit-ttd-omega_s-subnormal", [*ttd, "omega_s=1e-320"], ("omega_s=1e-320", "exceeding the limit")),
        Case(
            "flag-fit-ttd-beta-grid-overflow",
            [*ttd, "beta_f=1e308", "--param", "beta_s=1e-10"],
            ("beta_f=1e+308", "line-search points", "exceeding the limit"),
        ),
        Case("flag-fit-param-twice", [*ttd, "E=2", "--param", "E=3"], ("--param", "'E' given twice", "'E=2'")),
        Case(
            "flag-fit-normalize-twice",
            [
                "fit",
                "--method",
                "spioc",
                "--system",
                "sys1",
                "--data",
                "train.npz",
                "--out",
                "o.json",
                "--normalize",
                "x1=7",
                "--normalize",
                "x2=1",
            ],  # fmt: skip
            ("--normalize given twice", "x2=1"),
        ),
        Case("flag-fit-out-twice", [*fit, "--method", "spioc", "--out", "p.json"], ("--out given twice",)),
        Case("flag-demos-N-twice", [*demos, "--N", "5", "--N", "6"], ("--N given twice",)),
        Case("flag-demos-param-twice", [*demos, "--param", "k=1", "--param", "k=2"], ("'k' given twice",)),
        Case("flag-demos-Ts-subnormal", [*demos, "--Ts", "5e-324"], ("--Ts", "must be >= 1e-09")),
        Case("flag-demos-Ts-tiny", [*demos, "--Ts", "1e-12"], ("--Ts", "must be >= 1e-09")),
        Case(
            "flag-plot-out-no-dir",
            ["plot", "--estimate", "est.json", "--data", "train.npz", "--out", "nodir/f.png"],
            ("--out", "nodir", "does not exist"),
        ),  # fmt: skip
        Case(
            "flag-score-json-twice",
            ["score", "--estimate", "est.json", "--data", "train.npz", "--data", "x.npz"],
            ("--data given twice",),
        ),  # fmt: skip
    ]
    for key, value in (("m", "0"), ("m", "-1"), ("m", "-0.0")):
        cases.append(
            Case(f"flag-demos-spring1-{key}={value}", [*demos, "--param", f"{key}={value}"], (f"{key}=", "> 0"))
        )
    for system, key in (("sys1", "m1"), ("sys1", "m3"), ("sys2", "m"), ("sys2", "l")):
        argv = ["demos", "--system", system, "--out", "o.npz", "--param", f"{key}=0"]
        cases.append(Case(f"flag-demos-{system}-{key}=0", argv, (f"'{system}'", f"{key}=0.0", "> 0")))
    long = "x" * 1_000_000
    cases.append(Case("flag-demos-long-system-name", ["demos", "--system", long, "--out", "o.npz"],
                      ("characters cut", "unknown system")))  # fmt: skip
    return cases


def more_file_cases() -> list[Case]:
    """NPZ values bounded like the flags, long names cut, all-zero true weights, asv result files."""
    g = good()["arrays"]
    fit = ["fit", "--method", "spioc", "--system", "sys1", "--data", "bad.npz", "--out", "out.json"]
    conv = ["convert", "bad.npz", "out.csv"]
    cases = []
    for name, ts in (("subnormal", 5e-324), ("1e-12", 1e-12), ("1e200", 1e200), ("2e6", 2e6)):
        t = g["t"] / 0.1 * ts if ts < 1e100 else g["t"]
        body = _npz(Ts=np.array(ts), t=t)
        cases.append(Case(f"npz-Ts-{name}", conv, ("bad.npz", "'Ts'"), {"bad.npz": body}))
    long = "s" * 1_000_000
    names = np.array([long, *g["state_names"][1:]])
    cases.append(
        Case("npz-state-name-1MB-cut", fit, ("bad.npz", "characters cut"), {"bad.npz": _npz(state_names=names)})
    )
    score = ["score", "--estimate", "est.json", "--data", "bad.npz"]
    zeros = _npz(theta=np.zeros_like(g["theta"]))
    cases.append(
        Case("npz-score-all-zero-true-weights", score, ("'theta'", "every true weight is zero"), {"bad.npz": zeros})
    )
    asv = ["perf", "--results", "asv"]
    dirs = {"asv": None, "asv/m": None}
    grid = [[repr(i) for i in range(1000)]] * 4
    run = {"commit_hash": "a" * 40, "date": 1_700_000_000_000, "env_name": "e", "params": {"machine": "m"},
           "result_columns": ["result", "params", "started_at"]}  # fmt: skip

    def asv_file(**changes) -> bytes:
        return json.dumps({**run, "results": {"b.B.time_x": [[0.5], [["1"]], 1]}, **changes}).encode()

    for k, body, culprit in (
        ("grid-10^12", asv_file(results={"b.B.time_x": [None, grid, 1]}), "1000 x 1000 x 1000 x 1000"),
        ("top-level-list", b"[1, 2]", "top level is a list"),
        ("int-400-digits", b'{"date": ' + b"9" * 400 + b"}", "integer of 400 digits"),
        ("results-list", asv_file(results=[1]), "'results' must be an object"),
        ("columns-not-strings", asv_file(result_columns=[1, 2]), "'result_columns' must be a list of strings"),
        ("params-not-lists", asv_file(results={"b.B.time_x": [[0.5], ["1"], 1]}), "list of lists of strings"),
        ("result-strings", asv_file(results={"b.B.time_x": [["a"], [["1"]], 1]}), "list of numbers or null"),
        ("result-too-long", asv_file(results={"b.B.time_x": [[1.0, 2.0], [["1"]], 1]}), "2 entries for 1"),
        ("date-string", asv_file(date="today"), "field 'date'"),
        ("date-huge", asv_file(date=1e300), "field 'date'"),
        ("machine-number", asv_file(params={"machine": 5}), "'machine' must be a string"),
        ("deep", b'{"results": ' + b"[" * 100000 + b"]" * 100000 + b"}", "nested too deeply"),
        ("not-json", b"{nope", "not valid JSON"),
        ("not-utf8", b'{"a": "\xff"}', "not valid UTF-8"),
        ("no-results", b'{"date": 1}', "not an asv 0.6 result file"),
    ):
        files = {**dirs, "asv/m/aaaaaaaa-e.json": body}
        cases.append(Case(f"asv-perf-{k}", asv, ("aaaaaaaa-e.json", culprit), files))
        beside = {**files, "asv/m/00000000-e.json": asv_file()}  # a good file too: kept, the bad one named
        cases.append(Case(f"asv-perf-{k}-beside-a-good-file", asv, ("warning: skipped", "aaaaaaaa-e.json", culprit),
                          beside, code=0))  # fmt: skip
    bench = {**dirs, "asv/benchmarks.json": b"[1]", "asv/m/aaaaaaaa-e.json": asv_file()}
    cases.append(Case("asv-perf-benchmarks-json-list", asv, ("benchmarks.json", "top level is a list"), bench, code=0))
    return cases


def generated_cases() -> list[Case]:
    """The same refusals through every command that reads the file, and every dimension of the headers."""
    e, g = good()["estimate"], good()["arrays"]
    cases = []
    # an estimate's path plugin: refused without the flag, checked by its syntax tree with it, by every reader
    readers = {
        "plot": lambda est: ["plot", "--estimate", est, "--data", "train.npz", "--out", "f.png"],
        "compare": lambda est: ["compare", est, "--data", "train.npz"],
    }
    for cmd, argv in readers.items():
        for name, changes in (
            ("method_class", lambda spec: {"method": "x", "method_class": spec}),
            ("system.class_spec", lambda spec: {"system": {**e["system"], "name": "x", "class_spec": spec}}),
        ):
            short = name.split(".")[-1].replace("_", "-")
            cases.append(Case(f"est-{cmd}-{short}-refused", argv("bad.json"), (f"{name!r}", "--allow-path-plugins"),
                              {"bad.json": _est(**changes("evil.py:Evil"))}))  # fmt: skip
            for k, spec, files, culprit in (
                ("no-class", "evil.py:Evil", {}, "defines no top-level class 'Evil'"),
                ("not-subclass", "notsub.py:Evil", {"notsub.py": NOT_SUBCLASS}, "not a subclass"),
                ("fake-base", "fakebase.py:Evil", {"fakebase.py": FAKE_BASE}, "not a subclass"),
                ("syntax-error", "syntax.py:Evil", {"syntax.py": b"class Evil(:\n"}, "not valid Python source"),
                ("missing-file", "nofile.py:Evil", {}, "cannot read"),
            ):
                files = {**files, "bad.json": _est(**changes(spec))}
                argv_ = [*argv("bad.json"), "--allow-path-plugins"]
                cases.append(Case(f"est-{cmd}-allowed-{short}-{k}", argv_, (f"{name!r}", spec, culprit), files))
    nan_theta = [[float("nan")] * len(e["theta"][0])] * len(e["theta"])
    for cmd, argv in readers.items():  # malformed estimates through the other readers
        for k, body, culprit in (
            ("not-json", b"{not json", "bad.json"),
            ("a-list", b"[1, 2]", "not an iocbench estimate"),
            ("wrong-format", _est(format="other/1"), "other/1"),
            ("theta-nan", _est(theta=nan_theta), "NaN"),
            ("missing-theta", _est(theta=None), "theta"),
            ("int-400-digits", b'{"format": ' + b"9" * 400 + b"}", "integer of 400 digits"),
        ):
            cases.append(Case(f"est-{cmd}-{k}", argv("bad.json"), ("bad.json", culprit), {"bad.json": body}))
    # NPZ: each dimension of each member's header off by one, refused from the headers
    fit = ["fit", "--method", "spioc", "--system", "sys1", "--data", "bad.npz", "--out", "out.json"]
    for key in ("x", "u", "t", "theta"):
        arr = g[key]
        for axis in range(arr.ndim):
            if key == "u" and axis == 1:
                continue  # u's N defines N: the others are blamed (covered by x and t)
            cut = np.take(arr, range(arr.shape[axis] - 1), axis=axis)
            blamed = "u" if (key, axis) == ("x", 0) else key  # x's D defines D: u disagrees with it
            cases.append(Case(f"npz-{key}-axis{axis}-short", fit, ("bad.npz", f"'{blamed}'", "shape", "expected"),
                              {"bad.npz": _npz(**{key: cut})}))  # fmt: skip
    # options given twice: the second would silently win
    for k, argv, flag in (
        ("demos-system", ["demos", "--system", "sys1", "--system", "sys2", "--out", "o.npz"], "--system"),
        (
            "demos-profile",
            ["demos", "--system", "sys1", "--profile", "constant", "--profile", "theta_m1", "--out", "o.npz"],
            "--profile",
        ),  # fmt: skip
        ("demos-count", ["demos", "--system", "sys1", "--count", "2", "--count", "3", "--out", "o.npz"], "--count"),
        ("demos-seed", ["demos", "--system", "sys1", "--seed", "2", "--seed", "3", "--out", "o.npz"], "--seed"),
        ("demos-noise", ["demos", "--system", "sys1", "--noise", "0", "--noise", "0.1", "--out", "o.npz"], "--noise"),
        (
            "fit-method",
            [
                "fit",
                "--method",
                "spioc",
                "--method",
                "ttd-ioc",
                "--system",
                "sys1",
                "--data",
                "train.npz",
                "--out",
                "o.json",
            ],
            "--method",
        ),  # fmt: skip
        (
            "score-estimate",
            ["score", "--estimate", "est.json", "--estimate", "x.json", "--data", "train.npz"],
            "--estimate",
        ),  # fmt: skip
        (
            "plot-demo",
            ["plot", "--estimate", "est.json", "--data", "train.npz", "--out", "f.png", "--demo", "0", "--demo", "1"],
            "--demo",
        ),  # fmt: skip
        ("run-results", ["run", "tiny", "--results", "a", "--results", "b", "--dry-run"], "--results"),
        ("run-workers", ["run", "tiny", "--workers", "1", "--workers", "2", "--dry-run"], "--workers"),
        ("convert-Ts", ["convert", "train.csv", "o.npz", "--Ts", "0.1", "--Ts", "0.2"], "--Ts"),
        ("report-out", ["report", "--out", "a.html", "--out", "b.html"], "--out"),
    ):
        cases.append(Case(f"flag-{k}-twice", argv, (f"{flag} given twice",)))
    for value in ("5e-324", "1e-12", "1e7"):
        cases.append(Case(f"flag-convert-Ts={value}", ["convert", "train.csv", "o.npz", "--Ts", value], ("--Ts",)))
    dry = ["run", "study.toml", "--dry-run", "--results", "runs"]
    deep = study_text() + b"x = " + b"[" * 100000 + b"]" * 100000 + b"\n"
    cases.append(Case("toml-nested-100000-deep", dry, ("study.toml", "not valid TOML"), {"study.toml": deep}))
    big = study_text() + b"# " + b"x" * (4 * 2**20) + b"\n"
    cases.append(Case("toml-over-4-MB", dry, ("study.toml", "exceeds the limit 4194304 bytes"), {"study.toml": big}))
    for value in ("5e-324", "1e-12"):
        cases.append(Case(f"toml-Ts={value}", dry, ("study.toml", "'Ts'", ">= 1e-09"),
                          {"study.toml": study_text(Ts=value)}))  # fmt: skip
    return cases


def all_cases() -> list[Case]:
    cases = npz_cases() + csv_cases() + toml_cases() + estimate_cases() + plugin_cases() + flag_cases()
    cases += hostile_plugin_cases() + more_flag_cases() + more_file_cases() + generated_cases()
    ids = [c.id for c in cases]
    dup = sorted({i for i in ids if ids.count(i) > 1})
    assert not dup, dup
    return cases
