import numpy as np
import pytest
from scipy.integrate import solve_ivp

from gear_env import dynamics as dyn
from gear_env.geometry import contact_functions, mean_contact_length
from gear_env.noise import draw_delta_omega, mesh_frequencies
from gear_env.params import ModelParams

ZERO = np.zeros(dyn.N_STATE)


def _in_contact_params(**kw):
    # A heavy mean load keeps x13 far beyond the backlash (f(x) = x - b, smooth), and
    # mu = 0 with constant stiffness leaves only the smooth cos(θ) excitation.
    base = {"f_m": 3.0, "f_at": 0.2, "mu": 0.0}
    base.update(kw)
    return ModelParams(**base)


def _static_state(p: ModelParams) -> np.ndarray:
    """Static deflection solved by hand from MODEL.md with f_at = 0, mu = 0, in contact.

    With every rate 0: x4' = x10' = 0, so x14' = 0 gives k71 f = f_m; each bearing
    coordinate balances its share of the mesh force: k_i1 x = ± k_i2 f.
    """
    f = p.f_m / p.k71
    k2 = p.k2_values
    x = np.zeros(dyn.N_STATE)
    x[2] = -k2[1] * f / p.k1[1]
    x[4] = k2[2] * f / p.k1[2]
    x[8] = k2[4] * f / p.k1[4]
    x[10] = -k2[5] * f / p.k1[5]
    x[12] = p.b + f
    return x


def test_tables_are_the_exact_phase_functions():
    p = ModelParams(stiffness="contact-length", phi=0.3)
    n = 64
    tab = dyn.mesh_tables(p, n)
    theta = np.pi * np.arange(2 * n + 1) / n
    length, lam, big_lam = contact_functions(theta)
    assert np.array_equal(tab[:, dyn.T_LAM], lam)
    assert np.array_equal(tab[:, dyn.T_BIGLAM], big_lam)
    assert np.allclose(tab[:, dyn.T_KAPPA], length / mean_contact_length(), rtol=1e-15)
    assert np.allclose(tab[:, dyn.T_COS], np.cos(theta + 0.3), rtol=0, atol=1e-15)
    assert np.all(dyn.mesh_tables(ModelParams(), n)[:, dyn.T_KAPPA] == 1.0)


def test_rk4_is_fourth_order_on_a_smooth_case():
    p = _in_contact_params()
    x0 = _static_state(p.replace(f_at=0.0))
    x0[12] += 0.3
    omegas = np.full(5, 0.9)
    ref = dyn.period_map(x0, omegas, params=p, steps_per_period=2048)[-1]
    errs = [
        np.abs(dyn.period_map(x0, omegas, params=p, steps_per_period=n)[-1] - ref).max() for n in (16, 32, 64)
    ]
    ratios = [errs[0] / errs[1], errs[1] / errs[2]]
    assert all(13.0 < r < 19.0 for r in ratios), (errs, ratios)


@pytest.mark.parametrize("mu", [0.0, 0.5])
def test_agrees_with_scipy_dop853(mu):
    # Issue 2: 1e-6 on the Poincaré points after 100 periods at ω = 0.85. The reference
    # integrates the same equations with exact λ, Λ at continuous θ, period by period.
    p = ModelParams(mu=mu)
    omega, periods = 0.85, 100
    f = dyn.make_rhs(p, omega)
    y = ZERO.copy()
    ref = []
    for _ in range(periods):
        sol = solve_ivp(f, (0.0, 2 * np.pi / omega), y, method="DOP853", rtol=1e-10, atol=1e-12)
        y = sol.y[:, -1]
        ref.append(y)
    ref = np.array(ref)
    pts = dyn.period_map(ZERO, np.full(periods, omega), params=p, steps_per_period=256)
    assert np.abs(pts[-10:] - ref[-10:]).max() < 1e-6


def test_mu_zero_keeps_friction_direction_exactly_zero():
    rng = np.random.default_rng(3)
    p = ModelParams(mu=0.0, stiffness="contact-length")
    om = mesh_frequencies(1.2, 0.00522, 300, rng)
    pts = dyn.period_map(ZERO, om, params=p, steps_per_period=64)
    assert np.all(pts[:, [dyn.X1, dyn.X2, dyn.X7, dyn.X8]] == 0.0)
    assert np.abs(pts[:, dyn.X13]).max() > 0.5  # the rest does move
    # And with friction they do not stay zero.
    pts = dyn.period_map(ZERO, om, params=p.replace(mu=0.01), steps_per_period=64)
    assert np.abs(pts[:, dyn.X1]).max() > 0.0


def test_linear_limit_reaches_hand_computed_static_deflection():
    p = ModelParams(f_at=0.0, mu=0.0)
    static = _static_state(p)
    x0 = static.copy()
    x0[12] += 0.05  # stays in contact: x13 > b throughout
    pts = dyn.period_map(x0, np.full(3000, 1.0), params=p, steps_per_period=32)
    assert np.all(pts[:, dyn.X13] > p.b)
    assert np.abs(pts[-1] - static).max() < 1e-6


def test_same_seed_same_run_and_different_seeds_differ():
    def run(seed):
        om = mesh_frequencies(1.2, 0.00522, 200, np.random.default_rng(seed))
        return dyn.period_map(ZERO, om, steps_per_period=64)

    assert np.array_equal(run(7), run(7))
    assert not np.allclose(run(7), run(8))


def test_noise_statistics_and_redraw_floor():
    rng = np.random.default_rng(0)
    d = draw_delta_omega(rng, 0.5, 0.0522, 40000)
    assert np.all(0.5 + d >= 0.05 * 0.5)
    assert d.min() < -0.4  # the floor at -0.475 is reached, not clipped away
    d = draw_delta_omega(rng, 5.0, 0.0522, 40000)  # floor at -20 sd: plain N(0, variance)
    assert d.std() == pytest.approx(np.sqrt(0.0522), rel=0.02)
    assert abs(d.mean()) < 0.01
    rng = np.random.default_rng(0)
    state = rng.bit_generator.state
    assert np.array_equal(draw_delta_omega(rng, 1.0, 0.0, 5), np.zeros(5))
    assert rng.bit_generator.state == state  # variance 0 draws nothing


def test_batch_is_bit_identical_to_single():
    rng = np.random.default_rng(11)
    params = [ModelParams(mu=m) for m in (0.0, 0.01, 0.5)]
    omegas = np.stack([mesh_frequencies(w, 0.00522, 80, rng) for w in (0.6, 1.07, 1.3)])
    x0 = rng.normal(0, 0.1, size=(3, dyn.N_STATE))
    coefs = np.stack([p.pack() for p in params])
    tab = dyn.mesh_tables(params[0], 128)
    batch = dyn.period_map_batch(x0, omegas, coefs, tab, 128)
    for j, p in enumerate(params):
        single = dyn.period_map(x0[j], omegas[j], params=p, steps_per_period=128)
        assert np.array_equal(batch[j], single)
    tail = dyn.period_map_batch(x0, omegas, coefs, tab, 128, record=5)
    assert np.array_equal(tail, batch[:, -5:])


def test_inplace_forms_match_and_time_history_hits_poincare_points():
    om = np.full(30, 0.9)
    c = ModelParams().pack()
    tab = dyn.mesh_tables(ModelParams(), 64)
    x = ZERO.copy()
    out = np.empty((30, dyn.N_STATE))
    dyn.advance(x, om, c, tab, 64, out)
    pts = dyn.period_map(ZERO, om, steps_per_period=64)
    assert np.array_equal(out, pts) and np.array_equal(x, pts[-1])
    tau, xs = dyn.time_history(ZERO, om, steps_per_period=64)
    assert np.array_equal(xs[64::64], pts)
    assert tau[-1] == pytest.approx(30 * 2 * np.pi / 0.9)


def test_added_mesh_damping_damps():
    om = np.full(400, 1.2)
    free = dyn.period_map(ZERO, om, steps_per_period=64, record=100)
    damped = dyn.period_map(ZERO, om, params=ModelParams(delta_xi=0.3), steps_per_period=64, record=100)
    assert np.ptp(damped[:, dyn.X13]) < 0.1 * np.ptp(free[:, dyn.X13])


@pytest.mark.parametrize(
    ("call", "fragment"),
    [
        (lambda: dyn.period_map(np.zeros(3), [1.0]), "`x0` must have shape (14,)"),
        (lambda: dyn.period_map(ZERO, [1.0, -1.0]), "`omegas`"),
        (lambda: dyn.period_map(ZERO, [np.nan]), "`omegas`"),
        (lambda: dyn.period_map(ZERO, [1.0], steps_per_period=4), "`steps_per_period`"),
        (lambda: dyn.period_map(np.full(14, np.inf), [1.0]), "`x0` must be finite"),
        (lambda: dyn.period_map(ZERO, [1.0], record=3), "`record`"),
        (
            lambda: dyn.period_map_batch(
                np.zeros((2, 14)), np.ones((3, 4)), ModelParams().pack(), dyn.mesh_tables(ModelParams(), 8), 8
            ),
            "`omegas` must have 2 rows",
        ),
        (
            lambda: dyn.period_map_batch(
                np.zeros((2, 14)),
                np.ones((2, 4)),
                ModelParams().pack(),
                dyn.mesh_tables(ModelParams(), 16),
                8,
            ),
            "`tables`",
        ),
        (lambda: draw_delta_omega(np.random.default_rng(), -1.0, 0.1, 3), "`omega`"),
        (lambda: draw_delta_omega(np.random.default_rng(), 1.0, -0.1, 3), "`variance`"),
        (lambda: mesh_frequencies(1.0, 0.1, 3, None), "`rng`"),
    ],
)
def test_bad_input_raises_one_sentence(call, fragment):
    with pytest.raises(ValueError) as err:
        call()
    assert fragment in str(err.value) and "\n" not in str(err.value)
