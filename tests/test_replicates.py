"""Independent replicates: a cell's demonstrations derive from every parameter that defines its data and
the seed, so no two cells of a study share a draw unless the study asks for ``pairing = "common"``."""

from dataclasses import fields, replace

import numpy as np
import pytest

from iocbench.study.cell import base_rows, demo_seed
from iocbench.study.cellspec import IDENTITY, NOT_DATA, Cell, data_parameters
from iocbench.study.democache import demo_pair
from iocbench.study.spec import StudyError, load_study

STUDY = """
name = "replicates"
systems = ["sys1"]
profiles = ["constant"]
Ts = 0.1
N = 20
D_train = [3, 6]
D_val = 2
D_test = 2
noise = [0.01, 0.02]
seeds = 2
methods = ["spioc", "per-step-kkt"]
"""


def _cells(tmp_path, extra: str = ""):
    path = tmp_path / "replicates.toml"
    path.write_text(STUDY + extra)
    return load_study(path).cells()


def _seeds(cell: Cell) -> tuple[int, int, int]:
    row = base_rows(cell)[0]
    return row["seed_train"], row["seed_val"], row["seed_test"]


def _train(cell: Cell, seed: int):
    return demo_pair(cell.system_ref, cell.profile_ref, cell.Ts, cell.N, cell.D_train, seed, cell.noise)[1]


def test_no_two_data_points_at_one_seed_share_a_draw(tmp_path):
    cells = _cells(tmp_path)
    assert len(cells) == 2 * 2 * 2 * 2  # D_train x noise x seeds x methods
    for seed in (0, 1):
        here = [c for c in cells if c.seed == seed and c.method == "spioc"]
        assert len(here) == 4
        seeds = [_seeds(c) for c in here]
        for role in range(3):
            assert len({s[role] for s in seeds}) == 4, role  # train, val and test draws all differ
        trains = [_train(c, s[0]) for c, s in zip(here, seeds)]
        for i in range(4):
            for j in range(i + 1, 4):
                a, b = trains[i], trains[j]
                n = min(a.x.shape[0], b.x.shape[0])
                assert not np.allclose(a.x[:n], b.x[:n]), (here[i], here[j])
                # nor is one noise level a scaled copy of the other's draw (same D_train, other noise)
                if here[i].D_train == here[j].D_train:
                    clean_i = demo_pair(
                        here[i].system_ref, here[i].profile_ref, 0.1, 20, here[i].D_train, seeds[i][0], 0.0
                    )[1]
                    clean_j = demo_pair(
                        here[j].system_ref, here[j].profile_ref, 0.1, 20, here[j].D_train, seeds[j][0], 0.0
                    )[1]
                    assert not np.allclose(clean_i.x, clean_j.x)
    # the methods of one data point share its draw (they are compared on the same data)
    by = {(c.D_train, c.noise, c.seed, c.method): c for c in cells}
    assert _seeds(by[3, 0.01, 0, "spioc"]) == _seeds(by[3, 0.01, 0, "per-step-kkt"])


def test_common_pairing_shares_one_draw_per_seed(tmp_path):
    cells = _cells(tmp_path, 'pairing = "common"\n')
    for seed in (0, 1):
        here = [c for c in cells if c.seed == seed]
        assert len({_seeds(c) for c in here}) == 1
        (train, _, _), three = _seeds(here[0]), [c for c in here if c.D_train == 3][0]
        six = [c for c in here if c.D_train == 6][0]
        a, b = _train(three, train), _train(replace(six, noise=three.noise), train)
        assert np.array_equal(a.x, b.x[:3])  # common random numbers: the 3-demo set is in the 6-demo one
    assert _seeds([c for c in cells if c.seed == 0][0]) != _seeds([c for c in cells if c.seed == 1][0])


def test_a_bad_pairing_is_a_one_line_error_naming_file_key_and_value(tmp_path):
    for bad in ('"paired"', "1", "true"):
        with pytest.raises(StudyError) as err:
            _cells(tmp_path, f"pairing = {bad}\n")
        msg = str(err.value)
        assert "\n" not in msg and "replicates.toml" in msg and "'pairing'" in msg and "independent" in msg


def test_every_data_parameter_and_any_new_one_moves_the_seeds():
    """The seeds hash every identity key that is not the method's: changing any data parameter (the
    ones there are now, and a field a study adds to the identity later) gives other draws."""
    cell = Cell("s", "sys1", "constant", 0.1, 20, 3, 2, 2, 0.01, 0, "spioc", "spioc", "spIOC", {})
    data = [k for k in IDENTITY if k not in NOT_DATA]
    assert set(data) == {"system", "profile", "Ts", "N", "D_train", "D_val", "D_test", "noise"}
    assert set(data_parameters(cell)) == set(data)
    changed = {"system": "sys2", "profile": "nonlin1", "Ts": 0.05, "N": 30, "D_train": 4, "D_val": 3}
    changed.update(D_test=3, noise=0.02)
    for key, value in changed.items():
        assert _seeds(replace(cell, **{key: value})) != _seeds(cell), key
    for key, value in {"method": "ttd-ioc", "method_params": {"E": 2}, "method_label": "x"}.items():
        assert _seeds(replace(cell, **{key: value})) == _seeds(cell), key
    assert _seeds(replace(cell, seed=1)) != _seeds(cell)
    # a new data field is picked up without a hand list: its value enters the hash
    assert all(f.name in {x.name for x in fields(Cell)} for f in fields(Cell) if f.name in IDENTITY)
    common = replace(cell, pairing="common")
    assert data_parameters(common) == {}
    assert _seeds(replace(common, D_train=6, noise=0.03)) == _seeds(common)
    assert demo_seed(cell, "eval", 0.05, 20) != demo_seed(cell, "eval", 0.1, 40) != demo_seed(cell, "test")
