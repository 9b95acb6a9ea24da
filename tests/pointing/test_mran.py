"""MRAN: analytic gradient, the three growth tests, the EKF's covariance, learning the
2-link arm's inverse kinematics, pruning, and save/load that refuses damaged files."""

from __future__ import annotations

import math
import zipfile

import numpy as np
import pytest

from hal.config_schema import ConfigError
from pointing.learner.mran import MRAN, NotFittedError, read_npz
from pointing.learner.scaling import BoxScaler, RangeScaler

# --- the paper's arm, in the MRAN's scaled units (docs/ARCHITECTURE.md, "How we read the paper") ---

L1, L2 = 0.14, 0.20
LIMITS = ((math.radians(30), math.radians(110)), (math.radians(60), math.radians(180)))
LOWER = np.array([lim[0] for lim in LIMITS])
UPPER = np.array([lim[1] for lim in LIMITS])


def forward(q: np.ndarray) -> np.ndarray:
    j1, j2 = q[..., 0], q[..., 1]
    forearm = j1 + math.pi - j2
    return np.stack([L1 * np.cos(j1) + L2 * np.cos(forearm), L1 * np.sin(j1) + L2 * np.sin(forearm)], axis=-1)


GRID = np.stack(np.meshgrid(np.linspace(*LIMITS[0], 161), np.linspace(*LIMITS[1], 161)), -1).reshape(-1, 2)
BOX = BoxScaler.around(forward(GRID))  # the reachable box; metres stand in for pixels (linear camera)
JOINTS = RangeScaler(LIMITS)


def arm_samples(n: int, seed: int) -> tuple[np.ndarray, np.ndarray]:
    """Uniform babbling in joint space -> (scaled hand position, scaled joints)."""
    q = np.random.default_rng(seed).uniform(LOWER, UPPER, size=(n, 2))
    return BOX.transform(forward(q)), JOINTS.transform(q)


def rms_error(model: MRAN, X: np.ndarray, Y: np.ndarray) -> float:
    return float(np.sqrt(np.mean(np.sum((model.predict(X) - Y) ** 2, axis=1))))


def random_model(seed: int, n_inputs: int = 2, n_outputs: int = 2, n_units: int = 4) -> MRAN:
    rng = np.random.default_rng(seed)
    model = MRAN()
    model.partial_fit(np.zeros(n_inputs), np.ones(n_outputs))  # fixes the sizes, grows unit 0
    for _ in range(n_units - 1):
        model._grow(rng.normal(size=n_inputs), rng.normal(size=n_outputs), 1.0)
    model.theta_[:] = rng.normal(size=model.theta_.size)
    model.widths_[:] = rng.uniform(0.4, 1.5, size=n_units) * rng.choice([-1, 1], size=n_units)
    return model


# --- gradient ------------------------------------------------------------------------------------


@pytest.mark.parametrize("seed", range(6))
@pytest.mark.parametrize("dims", [(2, 2), (3, 1), (1, 3)])
def test_analytic_gradient_matches_central_differences(seed: int, dims: tuple[int, int]) -> None:
    d, m = dims
    model = random_model(seed, d, m, n_units=5)
    x = np.random.default_rng(100 + seed).normal(size=d) * 0.7
    B = model.gradient(x)
    assert B.shape == (model.theta_.size, m)
    h = 1e-6
    numeric = np.empty_like(B)
    theta = model.theta_.copy()
    for i in range(theta.size):
        model.theta_[:] = theta
        model.theta_[i] += h
        up = model.predict(x)
        model.theta_[:] = theta
        model.theta_[i] -= h
        down = model.predict(x)
        numeric[i] = (up - down) / (2 * h)
    model.theta_[:] = theta
    np.testing.assert_allclose(B, numeric, rtol=1e-5, atol=1e-8)


def test_ekf_steps_on_the_bias_alone_match_hand_computation() -> None:
    # No units: f = a0, B = I, so K = p I / (r + p) and P' = (p - p^2 / (r + p) + q0) I.
    model = MRAN(e1=10.0)  # growth impossible
    p0, r, q0 = 1.0, 0.1, 0.002
    result = model.partial_fit([0.3, -0.2], [0.5, -1.0])
    assert not result.grew and result.n_units == 0
    np.testing.assert_allclose(model.bias_, p0 / (r + p0) * np.array([0.5, -1.0]))
    p1 = p0 - p0 * p0 / (r + p0) + q0
    np.testing.assert_allclose(model.P_, p1 * np.eye(2))
    bias = model.bias_.copy()
    model.partial_fit([0.0, 0.0], [1.0, 1.0])
    np.testing.assert_allclose(model.bias_, bias + p1 / (r + p1) * (np.array([1.0, 1.0]) - bias))
    np.testing.assert_allclose(model.P_, (p1 - p1 * p1 / (r + p1) + q0) * np.eye(2))


# --- growth --------------------------------------------------------------------------------------


def test_first_sample_grows_the_first_unit_with_width_kappa_e3() -> None:
    model = MRAN()
    result = model.partial_fit([0.2, -0.1], [0.7, 0.4])
    assert result.grew and result.n_units == 1 and result.nearest_distance == math.inf
    np.testing.assert_array_equal(model.bias_, [0.0, 0.0])  # a0 starts at 0
    np.testing.assert_allclose(model.weights_[0], [0.7, 0.4])  # weight = error = y - 0
    np.testing.assert_allclose(model.centers_[0], [0.2, -0.1])
    assert model.widths_[0] == pytest.approx(0.87 * 0.4)
    np.testing.assert_array_equal(model.P_, np.eye(7))  # bias (2) and the new unit (2 + 2 + 1), p0 = 1
    np.testing.assert_allclose(model.predict([0.2, -0.1]), [0.7, 0.4])


def grown_once() -> MRAN:
    model = MRAN()
    model.partial_fit([0.0, 0.0], [0.5, 0.5])
    return model


def test_all_three_tests_passing_grows_with_width_kappa_times_distance() -> None:
    model = grown_once()
    x = np.array([0.9, 0.0])
    expected_error = np.array([0.1, 0.9]) - model.predict(x)
    result = model.partial_fit(x, [0.1, 0.9])
    assert result.grew and result.n_units == 2
    assert result.nearest_distance == pytest.approx(0.9) and result.nearest_distance > result.e3
    assert result.error_norm > model.e1 and result.rms_window > model.e2
    np.testing.assert_allclose(model.weights_[1], expected_error)
    np.testing.assert_allclose(model.centers_[1], x)
    assert model.widths_[1] == pytest.approx(0.87 * 0.9)
    P = model.P_
    assert P.shape == (12, 12)
    np.testing.assert_array_equal(P[7:, 7:], np.eye(5))  # new block: p0 I
    np.testing.assert_array_equal(P[7:, :7], 0.0)  # block-diagonal growth


def test_small_error_alone_blocks_growth() -> None:
    model = grown_once()
    x = np.array([0.9, 0.0])  # far from the centre: distance test passes
    y = model.predict(x) + np.array([0.03, 0.03])  # ||e|| = 0.042 < e1
    result = model.partial_fit(x, y)
    assert result.nearest_distance > result.e3 and result.rms_window > model.e2
    assert result.error_norm < model.e1
    assert not result.grew and result.n_units == 1


def test_near_centre_alone_blocks_growth() -> None:
    model = grown_once()
    x = np.array([0.1, 0.1])  # 0.14 from the centre, e3 = 0.4
    result = model.partial_fit(x, [-0.5, 1.5])
    assert result.error_norm > model.e1 and result.rms_window > model.e2
    assert result.nearest_distance < result.e3
    assert not result.grew and result.n_units == 1


def test_small_windowed_rms_alone_blocks_growth() -> None:
    # The window includes the current sample, so rms >= ||e|| / sqrt(M); with e1 = 0.05 and
    # e2 = 0.005 the RMS test can only fail alone when M > (e1 / e2)^2 = 100.
    model = MRAN(window=400)
    for i in range(399):  # exact fits: zero error, no growth, bias stays 0
        assert not model.partial_fit([0.0, i / 399], [0.0, 0.0]).grew
    result = model.partial_fit([0.5, 0.5], [0.06, 0.0])  # no units: distance infinite
    assert result.error_norm > model.e1 and result.nearest_distance == math.inf
    assert result.rms_window == pytest.approx(0.06 / 20) and result.rms_window < model.e2
    assert not result.grew and result.n_units == 0


def test_with_the_default_window_the_rms_test_never_blocks_alone() -> None:
    model = MRAN()
    for _ in range(200):
        model.partial_fit([0.0, 0.0], [0.0, 0.0])
    result = model.partial_fit([0.5, 0.5], [0.0501, 0.0])
    assert result.rms_window >= result.error_norm / math.sqrt(48) > model.e2
    assert result.grew


def test_e3_schedule_advances_on_every_sample() -> None:
    model = MRAN()
    assert model.e3_at(0) == 0.4
    assert model.e3_at(1000) == pytest.approx(0.4 * 0.999**1000)
    assert model.e3_at(1741) == pytest.approx(0.07, abs=1e-4)
    assert model.e3_at(5000) == 0.07
    e3s = []
    for _ in range(5):
        e3s.append(model.partial_fit([0.0, 0.0], [0.5, 0.5]).e3)  # only the first one grows
    assert model.n_seen_ == 5 and model.n_units_ == 1
    np.testing.assert_allclose(e3s, [0.4 * 0.999**n for n in range(5)])


@pytest.mark.parametrize("clock, counted", [("growth", 2), ("every", 5)])
def test_e3_clock_counts_growth_tests_not_replays(clock: str, counted: int, tmp_path) -> None:
    model = MRAN(e3_clock=clock)
    e3s = [model.partial_fit([0.0, 0.0], [0.5, 0.5]).e3]
    e3s += [model.partial_fit([0.1, 0.0], [0.4, 0.5], grow=False).e3 for _ in range(3)]
    e3s.append(model.partial_fit([0.9, 0.9], [0.1, 0.9]).e3)
    assert model.n_seen_ == counted
    assert e3s[-1] == pytest.approx(0.4 * 0.999 ** (1 if clock == "growth" else 4))
    model.save(tmp_path / "m.npz")
    assert MRAN.load(tmp_path / "m.npz").e3_clock == clock


def test_a_file_without_the_e3_clock_reads_as_every_sample_counting(tmp_path) -> None:
    arrays = trained(20).to_arrays()
    del arrays["e3_clock"]  # as a build before the field wrote it
    with open(tmp_path / "old.npz", "wb") as fh:
        np.savez(fh, **arrays)
    assert MRAN.load(tmp_path / "old.npz").e3_clock == "every"


def test_rms_window_is_over_the_last_m_samples() -> None:
    model = MRAN(window=3, e1=10.0)
    errors = [0.3, 0.4, 0.0, 0.0, 0.1]
    rms = []
    for e in errors:
        # the bias moves after each EKF step, so aim each target at the current prediction
        y = model.predict([0.0]) + e if model.fitted_ else np.array([e])
        rms.append(model.partial_fit([0.0], y).rms_window)
    sq = np.square(errors)
    expected = [math.sqrt(np.mean(sq[max(0, i - 2) : i + 1])) for i in range(5)]
    np.testing.assert_allclose(rms, expected, rtol=1e-12)


# --- EKF covariance over a long run, and learning the arm ----------------------------------------


@pytest.mark.parametrize("winner_only", [False, True])
def test_P_stays_symmetric_positive_definite_over_3000_arm_samples(winner_only: bool) -> None:
    X, Y = arm_samples(3000, seed=1)
    model = MRAN(winner_only=winner_only)
    for i, (x, y) in enumerate(zip(X, Y)):
        model.partial_fit(x, y)
        if i % 50 == 0 or i == len(X) - 1:
            P = model.P_
            np.testing.assert_array_equal(P, P.T)
            assert np.linalg.eigvalsh(P).min() > 0.0
    assert np.all(np.isfinite(model.theta_))
    Xt, Yt = arm_samples(1000, seed=99)
    assert rms_error(model, Xt, Yt) < 0.03


def test_mran_learns_the_arm_inverse_kinematics_from_600_babbling_samples() -> None:
    # The paper reports about 20 units for reaching. Measured (seeds 0-4): 19-23 units,
    # test RMS 0.035-0.047 in scaled units (about 2-2.6 deg on J1, 3-4 deg on J2).
    Xt, Yt = arm_samples(2000, seed=1234)
    before = []
    for seed in range(3):
        X, Y = arm_samples(600, seed)
        model = MRAN()
        for x, y in zip(X, Y):
            model.partial_fit(x, y)
        assert 14 <= model.n_units_ <= 28
        before.append(rms_error(model, Xt, Yt))
        assert before[-1] < 0.06
    naive = float(np.sqrt(np.mean(np.sum((Yt - Yt.mean(axis=0)) ** 2, axis=1))))
    assert max(before) < naive / 5


def test_predict_single_and_batch_agree() -> None:
    model = random_model(3)
    X = np.random.default_rng(0).normal(size=(7, 2))
    batch = model.predict(X)
    assert batch.shape == (7, 2)
    for x, row in zip(X, batch):
        np.testing.assert_allclose(model.predict(x), row, rtol=1e-12)


def test_predict_before_fit_is_refused() -> None:
    with pytest.raises(NotFittedError):
        MRAN().predict([0.0, 0.0])


def test_wrong_sizes_and_nan_are_refused() -> None:
    model = grown_once()
    with pytest.raises(ValueError, match="size"):
        model.partial_fit([0.0, 0.0, 0.0], [0.0, 0.0])
    with pytest.raises(ValueError, match="finite"):
        model.partial_fit([math.nan, 0.0], [0.0, 0.0])
    with pytest.raises(ValueError, match="shape"):
        model.predict(np.zeros((3, 3)))


@pytest.mark.parametrize(
    "bad", [{"e1": -1.0}, {"window": 0}, {"r": 0.0}, {"e3_decay": 1.5}, {"q0": math.nan}]
)
def test_bad_hyper_parameters_are_refused(bad: dict) -> None:
    with pytest.raises(ValueError, match=next(iter(bad))):
        MRAN(**bad)


# --- pruning -------------------------------------------------------------------------------------


def two_units(**kwargs) -> MRAN:
    model = MRAN(**kwargs)
    model.partial_fit([-0.8, 0.0], [0.5, 0.5])
    model.partial_fit([0.8, 0.0], [0.2, 0.9])
    assert model.n_units_ == 2
    return model


def test_pruning_removes_a_unit_that_contributes_nothing() -> None:
    model = two_units(prune=True, prune_window=10)
    model.weights_[1] = 0.0  # the unit at (0.8, 0) now contributes nothing anywhere
    live = model.theta_[2:7].copy()
    pruned_at = None
    for i in range(30):
        x = np.array([-0.8, 0.0]) + 0.01 * np.array([math.cos(i), math.sin(i)])
        result = model.partial_fit(x, model.predict(x))  # exact fits: only pruning can change things
        if result.pruned:
            assert pruned_at is None and result.pruned == (1,)
            pruned_at = i
    assert pruned_at == 9  # prune_window consecutive samples, counting the current one
    assert model.n_units_ == 1 and model.P_.shape == (7, 7) and model.prune_counts_.shape == (1,)
    np.testing.assert_allclose(model.centers_[0], [-0.8, 0.0])
    np.testing.assert_allclose(model.theta_[2:7], live, atol=1e-6)


def test_pruning_is_off_by_default() -> None:
    model = two_units(prune_window=10)
    model.weights_[1] = 0.0
    for i in range(30):
        x = np.array([-0.8, 0.01 * i])
        assert model.partial_fit(x, model.predict(x)).pruned == ()
    assert model.n_units_ == 2


def test_a_useful_unit_survives_pruning() -> None:
    model = two_units(prune=True, prune_window=5)
    for i in range(40):
        x = np.array([-0.8 + 1.6 * (i % 2), 0.0])
        assert model.partial_fit(x, model.predict(x)).pruned == ()
    assert model.n_units_ == 2


# --- save / load ---------------------------------------------------------------------------------


def trained(n: int = 300, **kwargs) -> MRAN:
    X, Y = arm_samples(n, seed=5)
    model = MRAN(**kwargs)
    for x, y in zip(X, Y):
        model.partial_fit(x, y)
    return model


def test_save_load_round_trip_gives_identical_predictions_and_training(tmp_path) -> None:
    model = trained(prune=True, prune_threshold=0.02, winner_only=True)
    path = tmp_path / "model.npz"
    model.save(path)
    back = MRAN.load(path)
    assert back.get_params() == model.get_params()
    Xt, Yt = arm_samples(500, seed=8)
    np.testing.assert_array_equal(back.predict(Xt), model.predict(Xt))
    for x, y in zip(Xt[:100], Yt[:100]):  # the learning state came along too
        assert back.partial_fit(x, y) == model.partial_fit(x, y)
    np.testing.assert_array_equal(back.theta_, model.theta_)
    np.testing.assert_array_equal(back.P_, model.P_)


def test_save_writes_exactly_the_given_path(tmp_path) -> None:
    path = tmp_path / "checkpoint"  # numpy would silently append .npz
    trained(50).save(path)
    assert path.exists() and not (tmp_path / "checkpoint.npz").exists()
    assert MRAN.load(path).n_seen_ == 50


def test_unfitted_model_round_trips(tmp_path) -> None:
    MRAN(e1=0.1).save(tmp_path / "m.npz")
    back = MRAN.load(tmp_path / "m.npz")
    assert back.e1 == 0.1 and not back.fitted_ and back.n_units_ == 0


def tamper(tmp_path, change) -> str:
    arrays = trained(100).to_arrays()
    change(arrays)
    path = tmp_path / "bad.npz"
    with open(path, "wb") as fh:
        np.savez(fh, **arrays)
    return str(path)


def _zero_width(a: dict) -> None:
    a["theta"][2 + 4] = 0.0  # unit 0's width: after its 2 weights and 2 centre coordinates


TAMPERED = [
    ("missing key", lambda a: a.pop("P"), "P: missing"),
    ("missing hyper-parameter", lambda a: a.pop("kappa"), "kappa: missing"),
    ("wrong shape", lambda a: a.update(P=a["P"][:-1, :-1]), "P: has shape"),
    ("theta length", lambda a: a.update(theta=a["theta"][:-1]), "theta: has 71 entries, not 2 + k * 5"),
    ("theta 2-D", lambda a: a.update(theta=a["theta"][None, :]), "theta: has shape (1, 72), expected a 1-D array"),
    ("prune counts", lambda a: a.update(prune_counts=np.zeros(3, dtype=np.int64)),
     "prune_counts: must hold one non-negative count per unit, (14,), has shape (3,)"),
    ("wrong dtype", lambda a: a.update(theta=a["theta"].astype(str)), "theta: has dtype"),
    ("float for an integer", lambda a: a.update(window=np.array(48.5)), "window: has dtype float64, expected integers"),
    ("integer for a boolean", lambda a: a.update(prune=np.array(1)), "prune: has dtype int64, expected booleans"),
    ("array for a scalar", lambda a: a.update(n_seen=np.array([1, 2])), "n_seen: has shape (2,), expected a single"),
    ("nan", lambda a: a["theta"].__setitem__(3, np.nan), "theta: holds non-finite"),
    ("asymmetric P", lambda a: a["P"].__setitem__((0, 1), a["P"][0, 1] + 1.0), "P: is not symmetric"),
    ("indefinite P", lambda a: a.update(P=-a["P"]), "P: is not positive definite"),
    ("bad hyper-parameter", lambda a: a.update(window=np.array(0)), "window: Input should be greater than or equal"),
    ("window too long", lambda a: a.update(error_window=np.ones(60)), "error_window: must hold at most 48"),
    ("sizes", lambda a: a.update(n_inputs=np.array(0)), "n_inputs: is 0 with n_outputs 2"),
    ("zero width", _zero_width, "theta: holds a unit of zero width"),
    ("extra key", lambda a: a.update(sneaky=np.zeros(2)), "sneaky: not part of the format"),
    ("wrong format", lambda a: a.update(format=np.array("something.else")), "format: Input should be 'pointing.mran'"),
    ("newer version", lambda a: a.update(version=np.array(2)), "version: Input should be 1"),
    ("pickled object", lambda a: a.update(theta=np.array([{"a": 1}], dtype=object)), "theta: cannot be read"),
]


@pytest.mark.parametrize("name,change,field", TAMPERED, ids=[t[0] for t in TAMPERED])
def test_load_refuses_tampered_files_naming_the_field(tmp_path, name, change, field) -> None:
    if name == "pickled object":  # our writer refuses object arrays; np.savez pickles them
        arrays = trained(100).to_arrays()
        change(arrays)
        path = str(tmp_path / "bad.npz")
        np.savez(path, **arrays)
    else:
        path = tamper(tmp_path, change)
    with pytest.raises(ConfigError) as info:
        MRAN.load(path)
    message = str(info.value)
    assert message.startswith(path + ": ") and field in message and "\n" not in message


@pytest.mark.parametrize("keep", [0.3, 0.7, 0.95, 0.999])
def test_load_refuses_truncated_files(tmp_path, keep) -> None:
    path = tmp_path / "model.npz"
    trained(100).save(path)
    data = path.read_bytes()
    path.write_bytes(data[: int(len(data) * keep)])
    with pytest.raises(ConfigError, match=r"\(archive\)|cannot be read") as info:
        MRAN.load(path)
    assert str(path) in str(info.value)


def test_load_refuses_a_damaged_member_naming_it(tmp_path) -> None:
    path = tmp_path / "model.npz"
    trained(100).save(path)
    with zipfile.ZipFile(path) as zf:
        members = {name: zf.read(name) for name in zf.namelist()}
    members["P.npy"] = members["P.npy"][:-16]  # a member cut short inside an intact archive
    with zipfile.ZipFile(path, "w") as zf:
        for name, data in members.items():
            zf.writestr(name, data)
    with pytest.raises(ConfigError, match="P: cannot be read"):
        read_npz(path)


def test_load_refuses_a_file_that_is_not_an_npz(tmp_path) -> None:
    path = tmp_path / "model.npz"
    path.write_text("hello")
    with pytest.raises(ValueError, match="archive"):
        MRAN.load(path)
    np.save(tmp_path / "bare.npy", np.zeros(3))
    with pytest.raises(ValueError, match="archive"):
        MRAN.load(tmp_path / "bare.npy")


def test_a_replayed_sample_never_grows_but_still_learns():
    from pointing.learner.mran import MRAN

    model = MRAN()
    model.partial_fit(np.array([0.0, 0.0]), np.array([0.5, 0.5]))
    far, target = np.array([0.9, -0.9]), np.array([0.1, 0.9])
    before = float(np.linalg.norm(target - model.predict(far)))
    result = model.partial_fit(far, target, grow=False)
    assert not result.grew and model.n_units_ == 1
    assert float(np.linalg.norm(target - model.predict(far))) < before
    assert model.partial_fit(far, target).grew  # the same sample, allowed to, grows
