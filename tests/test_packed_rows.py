"""PackedRows: the batch's per-run parameter rows as one shared row and the varied columns."""

import numpy as np
import pytest

import nonholo
from nonholo.compiled import compile_case, perturb, run_batch
from nonholo.compiled.packed_rows import PackedRows


def test_packed_rows_behave_as_the_dense_matrix_they_stand_for():
    rng = np.random.default_rng(3)
    base = rng.normal(size=40)
    n = 25
    dense = np.tile(base, (n, 1))
    rows = PackedRows(base, n)
    for _ in range(60):  # random writes of the forms the batch inputs use
        o = int(rng.integers(0, 36))
        size = int(rng.integers(1, 5))
        form = rng.integers(0, 4)
        if form == 0:
            v = rng.normal(size=(n, size))
            dense[:, o : o + size] = v
            rows[:, o : o + size] = v
        elif form == 1:
            i, v = int(rng.integers(0, n)), rng.normal(size=size)
            dense[i, o : o + size] = v
            rows[i, o : o + size] = v
        elif form == 2:
            v = rng.normal(size=n)
            dense[:, o] = v
            rows[:, o] = v
        else:  # read-modify-write, as the payload's second parameter block
            dense[:, o : o + size] = dense[:, o : o + size] + 1.5
            rows[:, o : o + size] = rows[:, o : o + size] + 1.5
        a, b = sorted(int(x) for x in rng.integers(0, n + 1, size=2))
        assert np.array_equal(rows[a:b], dense[a:b])
        assert np.array_equal(rows[:, o : o + size], dense[:, o : o + size])
        assert np.array_equal(rows[:, o], dense[:, o])
    assert np.array_equal(np.asarray(rows), dense)
    assert np.array_equal(rows[7], dense[7])
    assert rows.shape == dense.shape and len(rows) == n
    assert not np.array_equal(np.asarray(rows), np.tile(base, (n, 1)))  # the writes took effect
    assert rows.nbytes < dense.nbytes


def test_the_shared_row_is_not_changed_by_a_write():
    base = np.arange(6.0)
    rows = PackedRows(base, 3)
    rows[:, 1:3] = 9.0
    assert np.array_equal(base, np.arange(6.0)) and np.array_equal(rows.base, np.arange(6.0))
    assert np.array_equal(rows[2], [0, 9, 9, 3, 4, 5])
    with pytest.raises(ValueError):
        rows.base[0] = 1.0


def test_run_batch_keeps_only_the_varied_columns_per_run(paper):
    """A batch over q(0), plant parameters and estimates holds a few columns per run, not the whole row."""
    n = 400
    kw = perturb(paper, n, seed=5, q0=(0.3, 0.3, 0.2), plant_parameters=(0.2, 0.2, 0.0, 0.0), initial_estimates=0.2)
    res = run_batch(paper, t_final=0.2, **kw)
    cfg = res.inputs["cfg"]
    width = cfg.shape[1]
    assert cfg.shape == (n, width) and width > 50
    assert cfg.varied_columns.size < width / 4
    assert cfg.nbytes < 0.3 * n * width * 8  # far below the dense (N, len(cfg)) copy
    # each run's row is the one its inputs describe: rerunning run 17 alone from its row's parameters agrees
    one = run_batch(paper, t_final=0.2, **{k: v[17:18] for k, v in kw.items()})
    assert "measurement_noise.seed" not in compile_case(paper).layout.cfg  # the ideal loop has no noise seed to set
    differ = np.flatnonzero(np.asarray(one.inputs["cfg"])[0] != cfg[17])
    assert differ.size == 0  # the very row (a noisy case's rows differ in the run's seed alone: test_conditions)
    assert np.allclose(one.final_state[0], res.final_state[17], rtol=0, atol=1e-12)
    assert nonholo.compiled.batch_chunks.MAX_CHUNK_RUNS >= 64
