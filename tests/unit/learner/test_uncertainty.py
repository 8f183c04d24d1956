"""Models that say how sure they are: the sparse GP's numpy predictive against the exact GP and against gpytorch,
the heteroscedastic network following noise that grows with the input, artifacts with uncertainty round-tripping
(predictor = artifact, version 2 still loads), calibration figures of known cases, and bad uncertainty refused
with a message naming it."""

import json
import math
from pathlib import Path

import numpy as np
import pytest
import torch

from protocols import model_artifact as ma
from protocols.model_uncertainty import UncertaintyError, UncertaintySpec, rbf
from protocols.push_predictor import PushPredictor
from services.learner import probabilistic as pr
from services.learner.calibration import calibration_of, chi2_3_cdf
from services.learner.config import LearnerConfig, TrainingProtocol
from services.learner.features import PushData, Split

SHORT = TrainingProtocol(epochs_count=3, train_steps_count=150)
REF = ma.DataRef(datasets=("synthetic",), sha256="0" * 64, rows=1)


def _synthetic(n: int, seed: int) -> PushData:
    """Thesis-shaped inputs; outputs a smooth function of them plus noise whose size grows with d (input 4)."""
    rng = np.random.default_rng(seed)
    x = np.column_stack([rng.uniform(-0.1, 0.1, n), rng.uniform(-0.08, 0.08, n), rng.uniform(-3, 3, n),
                         rng.uniform(-0.5, 0.5, n), rng.uniform(0.005, 0.03, n)])  # fmt: skip
    d = x[:, 4]
    mean = np.column_stack([d * np.cos(x[:, 3]), d * np.sin(x[:, 3]), 2.0 * d * x[:, 3]])
    noise_std = (d / 0.03)[:, None] * np.array([0.002, 0.002, 0.01])
    return PushData(x, mean + rng.normal(size=(n, 3)) * noise_std, tuple(str(i) for i in range(n)))


def _split(n: int = 600) -> Split:
    return Split(_synthetic(n, 0), _synthetic(n // 3, 1), _synthetic(n // 3, 2))


def test_the_sparse_gp_with_every_point_inducing_is_the_exact_gp() -> None:
    rng = np.random.default_rng(0)
    x, y, xs = rng.uniform(0, 1, (40, 2)), rng.normal(size=40), rng.uniform(0, 1, (7, 2))
    ls, sf2, s2 = np.array([0.3, 0.5]), 1.3, 0.05
    alpha, gap = pr.titsias_arrays(x, y, x, ls, sf2, s2)
    k = rbf(xs, x, ls, sf2)
    mean = k @ alpha
    var = sf2 - np.einsum("nm,mk,nk->n", k, gap, k)
    kxx = rbf(x, x, ls, sf2) + s2 * np.eye(40)
    exact_mean = k @ np.linalg.solve(kxx, y)
    exact_var = sf2 - np.einsum("nm,mn->n", k, np.linalg.solve(kxx, k.T))
    # equal but for the jitter (1e-8 of the signal variance) that keeps Kmm invertible when Z = X
    assert mean == pytest.approx(exact_mean, abs=2e-5)
    assert var == pytest.approx(exact_var, abs=2e-5)


def test_the_gp_artifact_predicts_what_gpytorch_predicts() -> None:
    import gpytorch

    torch.set_num_threads(1)
    s = _split(300)
    trained = pr.fit_sparse_gp(s, LearnerConfig(), 0, REF, "gp-test", inducing_count=40, iterations=40)
    mean, cov = trained.artifact.predict_distribution(s.test.x)
    assert np.isfinite(mean).all() and (np.diagonal(cov, axis1=1, axis2=2) > 0).all()
    # gpytorch's own posterior mean for x_T with the fitted hyper-parameters: an exact GP on the Nystrom kernel
    # has the same mean as the Titsias predictive
    g = trained.artifact.manifest.uncertainty.gp.outputs[0]  # type: ignore[union-attr]
    norm = trained.artifact.manifest.normalisation
    assert norm is not None
    offset, span = norm.output_scaling()
    xt = torch.tensor(norm.normalise_inputs(s.train.x))
    yt = torch.tensor((s.train.y[:, 0] - offset[0]) / span[0])
    lik = gpytorch.likelihoods.GaussianLikelihood().double()
    lik.noise = g.noise_variance

    class Model(gpytorch.models.ExactGP):  # type: ignore[misc]
        def __init__(self) -> None:
            super().__init__(xt, yt, lik)
            self.mean_module = gpytorch.means.ConstantMean()
            self.mean_module.constant = g.mean_constant
            base = gpytorch.kernels.ScaleKernel(gpytorch.kernels.RBFKernel(ard_num_dims=5))
            base.outputscale = g.outputscale
            base.base_kernel.lengthscale = torch.tensor(g.lengthscales)
            z = torch.tensor(trained.artifact.weights[g.inducing])
            self.covar_module = gpytorch.kernels.InducingPointKernel(base, inducing_points=z, likelihood=lik)

        def forward(self, v):  # type: ignore[no-untyped-def]
            return gpytorch.distributions.MultivariateNormal(self.mean_module(v), self.covar_module(v))

    model = Model().double()
    model.eval()
    with torch.no_grad():
        theirs = model(torch.tensor(norm.normalise_inputs(s.test.x))).mean.numpy() * span[0] + offset[0]
    assert mean[:, 0] == pytest.approx(theirs, abs=2e-4 * span[0])  # both add jitter


def test_the_heteroscedastic_network_follows_noise_that_grows_with_the_push() -> None:
    torch.set_num_threads(1)
    s = _split(1500)
    cfg = LearnerConfig(protocol=TrainingProtocol(epochs_count=4, train_steps_count=200))
    trained = pr.train_heteroscedastic(s, cfg, 0, REF, "het-test")
    short, long = s.test.x[s.test.x[:, 4] < 0.012], s.test.x[s.test.x[:, 4] > 0.024]
    std_short = np.sqrt(trained.artifact.predict_distribution(short)[1][:, 0, 0]).mean()
    std_long = np.sqrt(trained.artifact.predict_distribution(long)[1][:, 0, 0]).mean()
    assert std_long > 1.8 * std_short, (std_short, std_long)  # the truth: 2.8x (d 0.009 vs 0.027 on average)


def test_ensemble_and_constant_models_round_trip_and_the_predictor_agrees(tmp_path: Path) -> None:
    torch.set_num_threads(1)
    s = _split(400)
    cfg = LearnerConfig(protocol=SHORT)
    ens = pr.train_ensemble(s, cfg, 0, REF, "ens-test", members=3)
    from services.learner.networks import N1
    from services.learner.training import train_net

    const = pr.with_constant_covariance(train_net(N1, s, cfg, 0, REF, "n1-test"), s.validation)
    for trained in (ens, const):
        folder = ma.write_artifact(tmp_path / trained.artifact.manifest.model_id, trained.artifact.manifest,
                                   trained.artifact.weights)  # fmt: skip
        loaded = PushPredictor.load(folder)
        assert loaded.artifact.manifest.version == 4 and loaded.has_uncertainty
        mean, cov = loaded.predict_distribution(s.test.x)
        ref_mean, ref_cov = trained.artifact.predict_distribution(s.test.x)
        assert mean == pytest.approx(ref_mean) and cov == pytest.approx(ref_cov)
        assert loaded.predict(s.test.x) == pytest.approx(ref_mean, abs=1e-6)  # float32 passes
    u = ens.artifact.manifest.uncertainty
    unscaled = u.model_copy(update={"covariance_scale": 1.0, "output_scales": (1.0, 1.0, 1.0)})
    raw = ma.ModelArtifact(ens.artifact.manifest.model_copy(update={"uncertainty": unscaled}), ens.artifact.weights)
    member_spread = raw.predict_distribution(s.test.x)[1] - raw.noise_covariance()
    assert (np.linalg.eigvalsh(member_spread) > -1e-15).all()  # members disagree: a positive semi-definite part


def test_an_ensemble_warm_started_from_another_begins_where_its_members_ended() -> None:
    """Each member of `init` is a model of its own that predicts what it predicted inside the ensemble; an ensemble
    started from it and trained a few steps is near it, one trained as few steps from scratch is not; `init` of
    another member count is refused naming it."""
    torch.set_num_threads(1)
    s = _split(400)
    cfg = LearnerConfig(protocol=SHORT)
    init = pr.train_ensemble(s, cfg, 0, REF, "ens-init", members=3).artifact
    for k in range(3):
        member = pr.ensemble_member(init, k)
        assert member.manifest.uncertainty is None and member.predict(s.test.x) == pytest.approx(
            init._heads_predict(s.test.x, k)
        )
    few = TrainingProtocol(epochs_count=1, train_steps_count=3)
    warm = pr.train_ensemble(s, cfg, 1, REF, "ens-warm", members=3, init=init, protocol=few).artifact
    cold = pr.train_ensemble(s, cfg, 1, REF, "ens-cold", members=3, protocol=few).artifact
    assert warm.manifest.training["warm_start_from"] == "ens-init" and "warm_start_from" not in cold.manifest.training
    assert warm.manifest.normalisation == init.manifest.normalisation

    def error(a: ma.ModelArtifact) -> float:
        return float(np.abs(a.predict(s.validation.x) - s.validation.y).mean())

    assert error(warm) < 1.2 * error(init) and error(cold) > 2 * error(init), (error(init), error(warm), error(cold))
    with pytest.raises(ValueError, match="ens-init is not an ensemble of 4 members: 3"):
        pr.train_ensemble(s, cfg, 1, REF, "ens-4", members=4, init=init, protocol=few)
    with pytest.raises(ValueError, match="has no ensemble member 3"):
        pr.ensemble_member(init, 3)


def test_a_version_2_artifact_loads_without_uncertainty(tmp_path: Path) -> None:
    manifest = ma.Manifest(
        model_id="lin", architecture="B0", created_ns=1,
        normalisation=ma.Normalisation(inputs_a=(0,) * 5, inputs_b=(1,) * 5, outputs_a=(0,) * 3, outputs_b=(1,) * 3),
        heads=(ma.Head(outputs=ma.THESIS_OUTPUTS, layers=(ma.Layer(weight="w", bias="b"),)),), data=REF,
    )  # fmt: skip
    folder = ma.write_artifact(tmp_path / "lin", manifest, {"w": np.ones((5, 3)), "b": np.zeros(3)})
    raw = json.loads((folder / "model.json").read_text())
    raw.pop("uncertainty")
    (folder / "model.json").write_text(json.dumps({**raw, "version": 2}))
    predictor = PushPredictor.load(folder)
    assert np.allclose(predictor.predict(np.ones((1, 5))), 5.0)
    with pytest.raises(UncertaintyError, match="model lin has no uncertainty"):
        predictor.predict_distribution(np.ones((1, 5)))


def _constant(cov: list[list[float]]) -> dict[str, object]:
    return {"kind": "constant", "noise_covariance": cov}


def test_bad_uncertainty_is_refused_naming_what_is_wrong(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="not positive definite"):
        UncertaintySpec.model_validate(_constant([[1, 2, 0], [2, 1, 0], [0, 0, 1]]))
    with pytest.raises(ValueError, match="variance is not positive"):
        UncertaintySpec.model_validate(_constant([[0, 0, 0], [0, 1, 0], [0, 0, 1]]))
    with pytest.raises(ValueError, match="finite number"):
        UncertaintySpec.model_validate(_constant([[math.nan, 0, 0], [0, 1, 0], [0, 0, 1]]))
    gp = {"output": "x_t_m", "inducing": "z", "mean_constant": 0, "outputscale": 1, "lengthscales": [1] * 5,
          "alpha": "a", "inverse_gap": "g"}  # fmt: skip
    for bad in (0.0, -1e-3):
        with pytest.raises(ValueError, match="a variance must be positive"):
            UncertaintySpec.model_validate({"kind": "sparse_gp", "gp": {"outputs": [{**gp, "noise_variance": bad}]}})
    # a covariance head whose weights hold NaN: refused when written and when loaded
    s = _split(200)
    trained = pr.train_heteroscedastic(s, LearnerConfig(protocol=TrainingProtocol(epochs_count=1, train_steps_count=5)),
                                       0, REF, "het-bad")  # fmt: skip
    art = trained.artifact
    folder = ma.write_artifact(tmp_path / "het", art.manifest, art.weights)
    bad = {**art.weights, "cov.b": np.full_like(art.weights["cov.b"], np.nan)}
    with pytest.raises(ma.ArtifactFormatError, match="het-bad: predicted covariance: the covariance holds NaN"):
        ma.write_artifact(tmp_path / "het2", art.manifest, bad)
    np.savez(folder / "weights.npz", **bad)
    with pytest.raises(ma.ArtifactFormatError, match="covariance holds NaN"):
        ma.load_artifact(folder)


def test_calibration_of_draws_from_the_predicted_gaussian_is_nominal() -> None:
    assert chi2_3_cdf(np.array([7.8147, 3.5059])) == pytest.approx([0.95, 0.68], abs=1e-4)
    rng = np.random.default_rng(1)
    n = 20_000
    a = rng.normal(size=(n, 3, 3)) * 0.01
    cov = a @ np.swapaxes(a, 1, 2) + 1e-6 * np.eye(3)
    mean = rng.normal(size=(n, 3)) * 0.01
    truth = mean + np.einsum("nij,nj->ni", np.linalg.cholesky(cov), rng.normal(size=(n, 3)))
    cal = calibration_of(mean, cov, truth, 0.5)
    assert cal.worst_gap_points() < 1.5, cal.coverage
    overconfident = calibration_of(mean, cov / 4, truth, 0.5)
    assert overconfident.coverage["joint"][0.68] < 0.3 and overconfident.nll > cal.nll


def test_recalibration_gives_each_output_its_own_scale_when_one_alone_cannot_fit() -> None:
    """Predictions right for x and y but 3x too sure for yaw (its variance 1/9 of the truth's): one scale cannot
    bring all three to nominal, a scale per output can; the correlations are kept."""
    rng = np.random.default_rng(2)
    n = 4000
    true_cov = np.array([[1.0, 0.3, 0.0], [0.3, 1.0, 0.0], [0.0, 0.0, 9.0]]) * 1e-6
    r = rng.normal(size=(n, 3)) @ np.linalg.cholesky(true_cov).T
    said = true_cov.copy()
    said[2, 2] /= 9.0
    fit = pr.fit_scales(np.broadcast_to(said, (n, 3, 3)).copy(), r)
    scaled = np.array(fit.outputs) * fit.single
    assert scaled[2] / scaled[0] == pytest.approx(9.0, rel=0.25), fit
    assert fit.worst_gap < 0.02 < fit.worst_gap_before, fit
    calibrated = calibration_of(np.zeros((n, 3)), np.broadcast_to(said, (n, 3, 3)) * _outer(scaled), r, 0.5)
    assert calibrated.worst_gap_points() == pytest.approx(fit.worst_gap * 100)


def test_output_scales_apply_to_the_artifacts_covariances_and_bad_ones_are_refused(tmp_path: Path) -> None:
    cov = [[4e-6, 1e-6, 0.0], [1e-6, 1e-6, 0.0], [0.0, 0.0, 1e-4]]
    manifest = ma.Manifest(
        model_id="lin", architecture="B0", created_ns=1,
        normalisation=ma.Normalisation(inputs_a=(0,) * 5, inputs_b=(1,) * 5, outputs_a=(0,) * 3, outputs_b=(1,) * 3),
        heads=(ma.Head(outputs=ma.THESIS_OUTPUTS, layers=(ma.Layer(weight="w", bias="b"),)),), data=REF,
        uncertainty=UncertaintySpec(kind="constant", noise_covariance=cov, covariance_scale=2.0,
                                    output_scales=(1.0, 4.0, 0.25)),
    )  # fmt: skip
    folder = ma.write_artifact(tmp_path / "lin", manifest, {"w": np.ones((5, 3)), "b": np.zeros(3)})
    _, got = PushPredictor.load(folder).predict_distribution(np.ones((2, 5)))
    assert got[0] == pytest.approx(2.0 * np.array(cov) * _outer(np.array([1.0, 4.0, 0.25])))
    for bad in ((1.0, 0.0, 1.0), (1.0, -2.0, 1.0), (math.nan, 1.0, 1.0), (1.0, 1.0, math.inf)):
        with pytest.raises(ValueError, match="output_scales"):
            UncertaintySpec.model_validate({**_constant(cov), "output_scales": bad})


def _outer(scales: np.ndarray) -> np.ndarray:
    d = np.sqrt(scales)
    return d[:, None] * d[None, :]


def _student_t_draws(n: int, cov: np.ndarray, dof: float, seed: int) -> np.ndarray:
    """Outcomes of a multivariate Student-t with covariance `cov`: a Gaussian of the scale matrix cov (dof - 2) /
    dof over sqrt(chi-square / dof)."""
    rng = np.random.default_rng(seed)
    g = rng.normal(size=(n, 3)) @ np.linalg.cholesky(cov * (dof - 2.0) / dof).T
    return g / np.sqrt(rng.chisquare(dof, size=n) / dof)[:, None]


def test_the_student_t_law_covers_heavy_tailed_outcomes_a_gaussian_of_the_same_covariance_does_not() -> None:
    """Outcomes of a Student-t with 4 degrees of freedom: the Gaussian with their true covariance holds too many
    inside its 68 % regions and too few inside its 95 % ones; the Student-t law with that covariance is nominal and
    its likelihood is higher. A t with a huge nu is the Gaussian."""
    n = 40_000
    cov = np.array([[4.0, 1.0, 0.0], [1.0, 2.0, 0.5], [0.0, 0.5, 9.0]]) * 1e-6
    truth = _student_t_draws(n, cov, 4.0, 3)
    covs, mean = np.broadcast_to(cov, (n, 3, 3)).copy(), np.zeros((n, 3))
    gaussian = calibration_of(mean, covs, truth, 0.5)
    assert gaussian.coverage["joint"][0.68] > 0.72 and gaussian.coverage["joint"][0.95] < 0.93, gaussian.coverage
    t = calibration_of(mean, covs, truth, 0.5, tail_dof=4.0)
    assert t.worst_gap_points() < 1.5, t.coverage
    assert t.nll < gaussian.nll - 0.05
    for bad in (2.0, 0.5, -4.0, math.nan, math.inf):  # no covariance, or no number: refused, not NaN figures
        with pytest.raises(ValueError, match="tail_dof must be finite and > 2"):
            calibration_of(mean[:10], covs[:10], truth[:10], 0.5, tail_dof=bad)
    near_gaussian = calibration_of(mean, covs, truth, 0.5, tail_dof=1e6)
    assert near_gaussian.nll == pytest.approx(gaussian.nll, abs=1e-4)
    for key, per in gaussian.coverage.items():
        assert near_gaussian.coverage[key] == pytest.approx(per, abs=1e-3), key


def test_recalibration_chooses_a_student_t_for_heavy_tails_and_keeps_the_gaussian_for_gaussian_outcomes() -> None:
    n = 3000
    cov = np.diag([4.0, 1.0, 9.0]) * 1e-6
    covs = np.broadcast_to(cov, (n, 3, 3)).copy()
    heavy = pr.fit_law(covs, _student_t_draws(n, cov, 4.0, 4))
    assert (
        heavy.tail_dof is not None
        and 3.0 <= heavy.tail_dof <= 6.0
        and heavy.nll < pr.fit_scales(covs, _student_t_draws(n, cov, 4.0, 4)).nll
    ), heavy
    assert heavy.worst_gap < 0.02 < pr.fit_scales(covs, _student_t_draws(n, cov, 4.0, 4)).worst_gap, heavy
    light = pr.fit_law(covs, np.random.default_rng(5).normal(size=(n, 3)) @ np.sqrt(cov))
    assert light.tail_dof is None, light


def test_an_artifact_carries_its_student_t_and_a_bad_tail_is_refused(tmp_path: Path) -> None:
    cov = [[4e-6, 0.0, 0.0], [0.0, 1e-6, 0.0], [0.0, 0.0, 1e-4]]
    manifest = ma.Manifest(
        model_id="lin-t", architecture="B0", created_ns=1,
        normalisation=ma.Normalisation(inputs_a=(0,) * 5, inputs_b=(1,) * 5, outputs_a=(0,) * 3, outputs_b=(1,) * 3),
        heads=(ma.Head(outputs=ma.THESIS_OUTPUTS, layers=(ma.Layer(weight="w", bias="b"),)),), data=REF,
        uncertainty=UncertaintySpec(kind="constant", noise_covariance=cov, tail_dof=5.0),
    )  # fmt: skip
    folder = ma.write_artifact(tmp_path / "lin-t", manifest, {"w": np.ones((5, 3)), "b": np.zeros(3)})
    predictor = PushPredictor.load(folder)
    assert predictor.tail_dof == 5.0
    assert predictor.artifact.manifest.version == ma.VERSION == 4
    _, got = predictor.predict_distribution(np.ones((2, 5)))
    assert got[0] == pytest.approx(np.array(cov))  # the law's covariance, whatever its tails
    for bad in (2.0, 1.0, -3.0, math.nan, math.inf):
        with pytest.raises(ValueError, match="tail_dof"):
            UncertaintySpec.model_validate({**_constant(cov), "tail_dof": bad})
