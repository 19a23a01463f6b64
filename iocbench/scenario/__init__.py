"""Scenario stages: the data a cell's methods see, beyond the generator's world.

A cell's data pass through stages, each a module with one job and the same contract:

- ``KEYS``: the keys of its study table, {key: what it means};
- ``check(table, system, where) -> table``: the table validated against the system (one-line
  :class:`ScenarioError` naming ``where``, the key and the value), with defaults filled in;
- a pure function applying it, deterministic in the rng/seed the cell passes.

Stages (study tables; any value may be a list, a grid axis, see :mod:`iocbench.scenario.studykeys`):

- ``[demonstrator]`` (:mod:`.demonstrator`): who produces the demonstrations (optimal, MPC, noisy
  closed loop);
- ``[mismatch]`` (:mod:`.mismatch`): the physical parameters the demonstrations come from, as factors
  of the nominal ones; methods get the nominal model;
- ``[observation]`` (:mod:`.observation`): what of the demonstrations is observed (states, inputs,
  sub-sampling, missing segments, per-channel noise, outliers), as values and a mask;
- ``data = "file.npz"`` (:mod:`.recorded`): recorded demonstrations instead of generated ones.

:mod:`.capabilities` decides whether a method can run on what is observed; :mod:`.celldata` composes
the stages for one cell.
"""

from __future__ import annotations


class ScenarioError(ValueError):
    """An invalid scenario table; the message names the place, the key and the value."""


#: the study tables (and the top-level ``data`` key) that are scenario stages
STAGES = ("demonstrator", "mismatch", "observation", "data")
