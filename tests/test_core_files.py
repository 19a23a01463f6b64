"""Acceptance: NPZ and CSV round-trip bit-exactly; broken files are rejected with a message naming
the file and the field; through the CLI (``iocbench convert``) nothing is written then."""

import csv
import io
import os

import numpy as np
import pytest

from iocbench.cli import main
from iocbench.core.data import Demonstrations
from iocbench.core.demofiles import DataError, load_demos, save_demos
from iocbench.core.generate import generate_demos
from iocbench.plugins import get_profile, get_system


@pytest.fixture(scope="module")
def sys1():
    return get_system("sys1")


@pytest.fixture(scope="module")
def demos(sys1):
    """Noisy demos: values with full 17-digit mantissas; t starts at t0 = 1.3 s."""
    return generate_demos(sys1, get_profile("theta_m1"), 0.1, 12, 3, seed=5, noise=0.01, t0=1.3)


@pytest.fixture(scope="module")
def good(tmp_path_factory, demos):
    d = tmp_path_factory.mktemp("good")
    return save_demos(demos, d / "good.npz"), save_demos(demos, d / "good.csv")


def test_npz_roundtrip_bit_exact(tmp_path, demos, sys1):
    back = load_demos(save_demos(demos, tmp_path / "d.npz"), system=sys1)
    assert back.equals(demos)
    assert back.Ts == 0.1 and back.theta is not None
    assert back.weight_names == sys1.weight_names
    with np.load(tmp_path / "d.npz") as raw:
        assert sorted(raw.files) == sorted(["x", "u", "t", "state_names", "input_names", "Ts", "theta", "weight_names"])
        assert raw["Ts"].shape == () and raw["state_names"].dtype.kind == "U"
    assert os.listdir(tmp_path) == ["d.npz"]  # no temporary left behind


def test_csv_roundtrip_bit_exact(tmp_path, demos, sys1):
    path = save_demos(demos, tmp_path / "d.csv")
    back = load_demos(path, system=sys1)
    assert back.theta is None  # weights are not in the CSV schema
    assert np.array_equal(back.x, demos.x) and np.array_equal(back.u, demos.u)
    assert np.array_equal(back.t, demos.t)
    assert back.Ts == demos.Ts and back.state_names == demos.state_names
    assert back.input_names == demos.input_names
    # CSV -> demos -> CSV reproduces the file byte for byte
    again = save_demos(back, tmp_path / "e.csv")
    assert again.read_bytes() == path.read_bytes()
    rows = list(csv.reader(io.StringIO(path.read_text())))
    assert rows[0] == ["demo", "k", "t", *sys1.state_names, *sys1.input_names]
    last = [r for r in rows[1:] if r[1] == str(demos.N)]
    assert len(last) == demos.D and all(c == "" for r in last for c in r[3 + sys1.n :])


@pytest.mark.parametrize("Ts", [0.05, 0.1, 0.02, 0.25])
def test_csv_infers_common_Ts_exactly(tmp_path, Ts):
    system = get_system("spring1")
    d = generate_demos(system, None, Ts, 8, 2, seed=0, t0=2.0)
    back = load_demos(save_demos(d, tmp_path / "d.csv"))
    assert back.Ts == Ts
    assert load_demos(tmp_path / "d.csv", Ts=Ts).Ts == Ts


def test_convert_npz_csv_npz(tmp_path, good, demos):
    assert main(["convert", str(good[0]), str(tmp_path / "a.csv")]) == 0
    assert main(["convert", str(tmp_path / "a.csv"), str(tmp_path / "b.npz"), "--system", "sys1"]) == 0
    back = load_demos(tmp_path / "b.npz")
    assert np.array_equal(back.x, demos.x) and np.array_equal(back.u, demos.u) and back.Ts == demos.Ts


# ---- broken files ---------------------------------------------------------------------------------
def _npz(raw, **changes):
    arrays = {k: raw[k] for k in raw.files}
    for k, v in changes.items():
        if v is None:
            arrays.pop(k)
        else:
            arrays[k] = v
    return arrays


def _csv_rows(path):
    return list(csv.reader(io.StringIO(path.read_text())))


def _csv_text(rows):
    buf = io.StringIO()
    csv.writer(buf, lineterminator="\n").writerows(rows)
    return buf.getvalue()


def broken_npz(raw):
    """name -> (arrays or bytes, field named in the message, load with system?)"""
    x, u, t = raw["x"], raw["u"], raw["t"]
    nan_u = u.copy()
    nan_u[1, 4, 2] = np.nan
    dec_t = t.copy()
    dec_t[0, 5] = dec_t[0, 3]
    names = raw["state_names"].copy()
    names[1] = names[0]
    return {
        "x wrong shape": (_npz(raw, x=x[:, :, :5]), "'x'", False),
        "u has NaN": (_npz(raw, u=nan_u), "'u'", False),
        "t decreasing": (_npz(raw, t=dec_t), "'t'", False),
        "t steps vs Ts": (_npz(raw, Ts=np.array(0.2)), "'t'", False),
        "missing Ts": (_npz(raw, Ts=None), "'Ts'", False),
        "missing x": (_npz(raw, x=None), "'x'", False),
        "Ts not scalar": (_npz(raw, Ts=np.array([0.1, 0.1])), "'Ts'", False),
        "Ts negative": (_npz(raw, Ts=np.array(-0.1)), "'Ts'", False),
        "duplicate state names": (_npz(raw, state_names=names), "'state_names'", False),
        "names not strings": (_npz(raw, input_names=np.arange(3)), "'input_names'", False),
        "names vs system": (_npz(raw, state_names=np.array(["a", "b", "c", "d", "e", "f"])), "'state_names'", True),
        "theta wrong shape": (_npz(raw, theta=raw["theta"][:, :-1]), "'theta'", False),
        "weight_names length": (_npz(raw, weight_names=raw["weight_names"][:-1]), "'theta'", False),
        "theta without weight_names": (_npz(raw, weight_names=None), "'weight_names'", False),
        "zero demos": (_npz(raw, x=x[:0], u=u[:0], t=t[:0], theta=raw["theta"][:0]), "'x'", False),
        "unexpected key": (_npz(raw, extra=np.zeros(2)), "'extra'", False),
        "empty file": (b"", "empty file", False),
        "garbage bytes": (b"this is not a zip archive at all", "not a readable NPZ", False),
    }


def broken_csv(rows, sys1):
    h, body = rows[0], rows[1:]
    n = sys1.n
    N = max(int(r[1]) for r in body)

    def edit(i, j, value):
        new = [r[:] for r in rows]
        new[i][j] = value
        return new

    last0 = next(i for i, r in enumerate(rows) if r[:2] == ["0", str(N)])
    return {
        "csv empty": ("", "empty file", False),
        "csv header only": (_csv_text([h]), "zero demonstrations", False),
        "csv non-numeric": (_csv_text(edit(3, 4, "abc")), "'x1dot'", False),
        "csv NaN": (_csv_text(edit(2, 3, "nan")), "'x1'", False),
        "csv k not contiguous": (_csv_text(edit(4, 1, "7")), "'k'", False),
        "csv ragged": (_csv_text([h] + [r for r in body if not (r[0] == "1" and r[1] == str(N))]), "ragged", False),
        "csv input on row k=N": (_csv_text(edit(last0, 3 + n, "0.5")), "'f1'", True),
        "csv input on row k=N, no system": (_csv_text(edit(last0, 3 + n, "0.5")), "'f1'", False),
        "csv missing column": (_csv_text([r[:5] + r[6:] for r in rows]), "'header'", True),
        "csv duplicate column": (_csv_text([h[:4] + ["x1"] + h[5:]] + body), "'header'", False),
        "csv decreasing t": (_csv_text(edit(4, 2, "0.0")), "'t'", False),
        "csv demo not contiguous": (_csv_text([h] + body[1:2] + [body[-1]] + body[2:-1]), "'demo'", False),
        "csv wrong field count": (_csv_text([h] + [body[0][:-2]] + body[1:]), "'row'", False),
        "csv bad header": (_csv_text([["run"] + h[1:]] + body), "'header'", False),
        "csv non-integer k": (_csv_text(edit(2, 1, "0.5")), "'k'", False),
    }


def _write_broken(tmp_path, good, sys1):
    cases = {}
    with np.load(good[0]) as raw:
        for name, (content, field, with_sys) in broken_npz(raw).items():
            path = tmp_path / (name.replace(" ", "_").replace("=", "") + ".npz")
            if isinstance(content, bytes):
                path.write_bytes(content)
            else:
                np.savez(path, **content)
            cases[name] = (path, field, with_sys)
    for name, (text, field, with_sys) in broken_csv(_csv_rows(good[1]), sys1).items():
        path = tmp_path / (name.replace(" ", "_").replace("=", "").replace(",", "") + ".csv")
        path.write_text(text)
        cases[name] = (path, field, with_sys)
    return cases


@pytest.fixture(scope="module")
def broken(tmp_path_factory, good, sys1):
    return _write_broken(tmp_path_factory.mktemp("broken"), good, sys1)


def test_at_least_ten_kinds(broken):
    assert len(broken) >= 30


def test_broken_files_rejected_naming_file_and_field(broken, sys1):
    for name, (path, field, with_sys) in broken.items():
        with pytest.raises(DataError) as info:
            load_demos(path, system=sys1 if with_sys else None)
        msg = str(info.value)
        assert path.name in msg, (name, msg)
        assert field in msg, (name, msg)
        assert "\n" not in msg, (name, msg)


def test_good_files_pass_the_same_checks(good, demos, sys1):
    """The checks that reject every broken file above accept the files they were made from."""
    for path in good:
        back = load_demos(path, system=sys1)
        assert np.array_equal(back.x, demos.x) and np.array_equal(back.u, demos.u), path.name


def test_cli_convert_broken_writes_nothing(tmp_path, broken, sys1, capsys):
    out_dir = tmp_path / "out"
    out_dir.mkdir()
    for name, (path, field, with_sys) in broken.items():
        for suffix in (".npz", ".csv"):
            out = out_dir / f"converted{suffix}"
            args = ["convert", str(path), str(out)] + (["--system", "sys1"] if with_sys else [])
            capsys.readouterr()
            assert main(args) != 0, name
            err = capsys.readouterr().err.strip()
            assert err.count("\n") == 0 and field in err, (name, err)
            assert os.listdir(out_dir) == [], name


def test_unknown_suffix_and_missing_file(tmp_path, demos):
    with pytest.raises(DataError, match="not supported"):
        save_demos(demos, tmp_path / "d.txt")
    with pytest.raises(DataError, match="not supported"):
        load_demos(tmp_path / "d.json")
    with pytest.raises(DataError, match="no such file"):
        load_demos(tmp_path / "absent.npz")
    assert main(["convert", str(tmp_path / "absent.csv"), str(tmp_path / "o.npz")]) != 0
    assert os.listdir(tmp_path) == []


def test_invalid_demos_are_not_saved_and_old_file_survives(tmp_path, demos):
    path = save_demos(demos, tmp_path / "d.npz")
    before = path.read_bytes()
    bad_x = demos.x.copy()
    bad_x[0, 0, 0] = np.inf
    bad = Demonstrations(bad_x, demos.u, demos.t, demos.state_names, demos.input_names, demos.Ts)
    for target in (path, tmp_path / "new.csv"):
        with pytest.raises(DataError, match="'x'"):
            save_demos(bad, target)
    assert path.read_bytes() == before
    assert os.listdir(tmp_path) == ["d.npz"]


def test_failed_write_leaves_nothing(tmp_path, demos, monkeypatch):
    def boom(*a, **k):
        raise OSError("disk full")

    monkeypatch.setattr(np, "savez", boom)
    with pytest.raises(OSError, match="disk full"):
        save_demos(demos, tmp_path / "d.npz")
    assert os.listdir(tmp_path) == []


def test_csv_with_bom_and_crlf(tmp_path, good, demos):
    text = good[1].read_text().replace("\n", "\r\n")
    path = tmp_path / "excel.csv"
    path.write_bytes(b"\xef\xbb\xbf" + text.encode())
    back = load_demos(path)
    assert np.array_equal(back.x, demos.x) and np.array_equal(back.u, demos.u)
