"""The semanticRelation reasoners: each fits and returns valid GA_r distributions."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

import graspaff.builtin
from graspaff.data import embedded_worlds, read_worlds
from graspaff.plugins import get_plugin_manager, load_registries
from graspaff.reasoners.common import (
    REGION_CLASSES,
    Encoder,
    ReasonerError,
    labels_of,
    parse_region,
)
from graspaff.types import ATTRIBUTES, Labels, World

SHARED = Path(__file__).resolve().parents[1].parent / "shared" / "datasets" / "ardon2019"
REGISTRIES = load_registries(get_plugin_manager([graspaff.builtin], entry_points=False))
NAMES = [
    n for n in ("l1_logistic", "decision_tree", "mln", "svm_kb") if n in REGISTRIES["reasoner"]
]


def build(name: str):
    return REGISTRIES["reasoner"].build(name)


@pytest.fixture(scope="module")
def worlds() -> list[World]:
    return embedded_worlds(200, seed=0, noise=0.1)


def check_ga(ga, affordances=None) -> None:
    assert set(ga.regions) <= set(REGION_CLASSES)
    assert np.all(np.isfinite(ga.p)) and np.all(np.isfinite(ga.p_affordance))
    assert np.all((ga.p >= 0) & (ga.p <= 1))
    assert np.all((ga.p_affordance >= 0) & (ga.p_affordance <= 1))
    # the joint over regions never exceeds the affordance's marginal
    assert np.all(ga.p.sum(axis=1) <= ga.p_affordance + 1e-9)
    if affordances is not None:
        assert set(ga.affordances) == set(affordances)


def test_the_baselines_are_registered() -> None:
    assert {"l1_logistic", "decision_tree"} <= set(REGISTRIES["reasoner"].names())


@pytest.mark.parametrize("name", NAMES)
@pytest.mark.parametrize(
    "attributes", [ATTRIBUTES, ("category",), ("shape", "material", "texture")]
)
def test_fits_and_predicts_valid_probabilities(name, attributes, worlds) -> None:
    reasoner = build(name)
    reasoner.fit(worlds, list(attributes), np.random.default_rng(0))
    labels = [labels_of(w, attributes) for w in worlds[:20]]
    batch = reasoner.predict_batch(labels)
    assert len(batch) == 20
    for ga, lab in zip(batch, labels, strict=True):
        check_ga(ga, {w.affordance for w in worlds})
        single = reasoner.predict(lab)
        np.testing.assert_allclose(single.p, ga.p, atol=1e-9)
        np.testing.assert_allclose(single.p_affordance, ga.p_affordance, atol=1e-9)


@pytest.mark.parametrize("name", NAMES)
def test_same_rng_same_answer_and_partial_evidence(name, worlds) -> None:
    a, b = build(name), build(name)
    a.fit(worlds, list(ATTRIBUTES), np.random.default_rng(3))
    b.fit(worlds, list(ATTRIBUTES), np.random.default_rng(3))
    query = Labels.certain({"shape": "cylinder", "category": "crockery"})
    np.testing.assert_allclose(a.predict(query).p, b.predict(query).p)
    check_ga(a.predict(query))
    check_ga(a.predict(Labels({})))  # nothing observed: still a distribution
    check_ga(a.predict(Labels.certain({"shape": "not_a_shape"})))  # unknown values are ignored


@pytest.mark.parametrize("name", NAMES)
def test_learns_an_obvious_rule(name) -> None:
    """Affordance fixed by the shape, region by the affordance: the top pair must follow."""
    rng = np.random.default_rng(0)
    rule = {"cube": ("to_stack", "1"), "sphere": ("to_shake", "2"), "cylinder": ("to_pour", "3")}
    worlds = []
    for _ in range(120):
        shape = str(rng.choice(list(rule)))
        values = {
            "shape": shape,
            "material": str(rng.choice(["glass", "plastic"])),
            "texture": "smooth",
            "category": "crockery",
            "location": "kitchen",
        }
        worlds.append(World(values, *rule[shape]))
    reasoner = build(name)
    reasoner.fit(worlds, ["shape", "material"], np.random.default_rng(0))
    for shape, (aff, region) in rule.items():
        ga = reasoner.predict(Labels.certain({"shape": shape, "material": "glass"}))
        top_a, top_r, _ = ga.ranked()[0]
        assert (top_a, top_r) == (aff, int(region)), (shape, ga.ranked()[:3])


def test_noisy_regions_teach_affordances_but_no_region_class() -> None:
    assert [parse_region(r) for r in ("1", "2", "3", "3-2", "23", "-1", "")] == [
        1,
        2,
        3,
        None,
        None,
        None,
        None,
    ]
    values = {
        "shape": "cube",
        "material": "glass",
        "texture": "smooth",
        "category": "crockery",
        "location": "kitchen",
    }
    worlds = [World(values, "to_stack", "2")] * 5 + [World(values, "to_pour", "3-2")] * 5
    for name in ("l1_logistic", "decision_tree"):
        reasoner = build(name)
        reasoner.fit(worlds, ["shape"], np.random.default_rng(0))
        ga = reasoner.predict(Labels.certain({"shape": "cube"}))
        assert "to_pour" in ga.affordances and set(ga.regions) == {2}
        check_ga(ga)


def test_encoder_soft_and_missing_labels() -> None:
    w = embedded_worlds(50, seed=1, noise=0.0)
    enc = Encoder.fit(w, ["shape", "material"])
    shapes = enc.vocabulary["shape"]
    x = enc.labels([Labels({"shape": {shapes[0]: 3.0, shapes[1]: 1.0}})])
    assert x.shape == (1, enc.width)
    assert x[0, 0] == pytest.approx(0.75) and x[0, 1] == pytest.approx(0.25)
    assert x[0, len(shapes) :].sum() == 0  # material unobserved
    with pytest.raises(ReasonerError):
        Encoder.fit([], ["shape"])


@pytest.mark.parametrize("name", NAMES)
def test_predict_before_fit_is_an_error(name) -> None:
    with pytest.raises(ReasonerError):
        build(name).predict(Labels({}))


@pytest.mark.skipif(not SHARED.exists(), reason="../shared/datasets/ardon2019 absent")
@pytest.mark.parametrize("name", NAMES)
def test_on_the_authors_data(name) -> None:
    worlds = read_worlds(SHARED / "data.txt")
    reasoner = build(name)
    reasoner.fit(worlds, list(ATTRIBUTES), np.random.default_rng(0))
    ga = reasoner.predict(
        Labels.certain(
            {
                "shape": "cylinder",
                "material": "glass",
                "texture": "smooth",
                "category": "crockery",
                "location": "kitchen",
            }
        )
    )
    check_ga(ga)
    assert ga.regions == (1, 2, 3) and len(ga.affordances) == 13
    assert ga.ranked()[0][0] in {"to_contain", "to_pour", "to_hand_over"}


@pytest.mark.skipif("mln" not in REGISTRIES["reasoner"], reason="graspaff.mln absent")
def test_mln_sums_out_hidden_attributes_exactly(worlds) -> None:
    """The component-wise sum over unobserved attributes equals brute-force enumeration."""
    import itertools

    from scipy.special import logsumexp

    reasoner = build("mln")
    reasoner.fit(worlds, list(ATTRIBUTES), np.random.default_rng(0))
    evidence = {"material": "glass", "texture": "smooth"}
    ga = reasoner.predict(Labels.certain(evidence))
    model, index, vocab = reasoner.model, reasoner._index, reasoner.vocabulary
    hidden = ["shape", "category", "location"]
    rows, keys = [], []
    for a, r, *h in itertools.product(
        range(len(ga.affordances)), range(len(ga.regions)), *(range(len(vocab[x])) for x in hidden)
    ):
        world = np.zeros(model.space.n_atoms, dtype=bool)
        for x, v in evidence.items():
            world[index[x][vocab[x].index(v)]] = True
        for x, k in zip(hidden, h, strict=True):
            world[index[x][k]] = True
        world[index["affordance"][a]] = world[index["region"][r]] = True
        rows.append(world)
        keys.append((a, r))
    energy = model.counts(np.array(rows)) @ model.weights
    p = np.exp(energy - logsumexp(energy))
    joint = np.zeros_like(ga.p)
    for (a, r), q in zip(keys, p, strict=True):
        joint[a, r] += q
    np.testing.assert_allclose(ga.p, joint, atol=1e-9)
    assert ga.explanation and all(c > 0 for _, c in ga.explanation)


@pytest.mark.skipif("mln" not in REGISTRIES["reasoner"], reason="graspaff.mln absent")
def test_mln_fixed_prior_learns_exactly_what_the_engine_learns(worlds) -> None:
    from graspaff.mln import MLN, Database, learn
    from graspaff.reasoners.mln import world_atoms

    reasoner = REGISTRIES["reasoner"].build("mln", sigma_grid=[], prior_sigma=1.0)
    attributes = ["shape", "category"]
    reasoner.fit(worlds, attributes, np.random.default_rng(0))
    dbs = [Database.from_atoms(world_atoms(w, attributes)) for w in worlds]
    ref = learn(MLN.from_text(reasoner.templates(attributes)), dbs, "bpll", prior_sigma=1.0)
    np.testing.assert_allclose(
        [f.weight for f in reasoner.mln.formulas], [f.weight for f in ref.formulas], atol=1e-9
    )
    assert reasoner.prior_sigma == 1.0 and reasoner.cv_scores == {}


@pytest.mark.skipif("mln" not in REGISTRIES["reasoner"], reason="graspaff.mln absent")
@pytest.mark.parametrize("metric", ["auc", "loglik"])
def test_mln_chooses_its_prior_by_grouped_cross_validation(worlds, metric) -> None:
    grid = [0.5, 2.0]
    reasoner = REGISTRIES["reasoner"].build("mln", sigma_grid=grid, cv_folds=3, cv_metric=metric)
    reasoner.fit(worlds, ["shape", "material"], np.random.default_rng(0))
    assert set(reasoner.cv_scores) == set(grid)
    best = max(reasoner.cv_scores.values())
    assert reasoner.cv_scores[reasoner.prior_sigma] == best
    for bad in ({"sigma_grid": [0.0]}, {"cv_metric": "accuracy"}, {"soft_evidence": "maybe"}):
        with pytest.raises(ReasonerError):
            REGISTRIES["reasoner"].build("mln", **bad)


def _soft_fixture(worlds, mode):
    reasoner = REGISTRIES["reasoner"].build("mln", sigma_grid=[], soft_evidence=mode)
    reasoner.fit(worlds, list(ATTRIBUTES), np.random.default_rng(0))
    shapes = reasoner.vocabulary["shape"][:2]
    return reasoner, shapes


@pytest.mark.skipif("mln" not in REGISTRIES["reasoner"], reason="graspaff.mln absent")
@pytest.mark.parametrize("mode", ["jeffrey", "virtual"])
def test_mln_certain_labels_are_unchanged_by_soft_evidence(worlds, mode) -> None:
    reasoner, shapes = _soft_fixture(worlds, mode)
    best, _ = _soft_fixture(worlds, "best")
    rest = {"material": "glass", "texture": "smooth"}
    certain = Labels.certain({"shape": shapes[0], **rest})
    padded = Labels({"shape": {shapes[0]: 1.0, shapes[1]: 0.0}, **certain.scores})
    for labels in (certain, padded):
        np.testing.assert_allclose(reasoner.predict(labels).p, best.predict(certain).p, atol=1e-12)


@pytest.mark.skipif("mln" not in REGISTRIES["reasoner"], reason="graspaff.mln absent")
def test_mln_soft_labels_interpolate(worlds) -> None:
    jeffrey, shapes = _soft_fixture(worlds, "jeffrey")
    virtual, _ = _soft_fixture(worlds, "virtual")
    given = {"material": "glass", "category": "crockery"}
    rest = Labels.certain(given).scores
    a, b = (jeffrey.predict(Labels.certain({"shape": s, **given})) for s in shapes)
    soft = Labels({"shape": {shapes[0]: 0.7, shapes[1]: 0.3}, **rest})
    # Jeffrey's rule with one scored attribute: exactly the mixture of the certain answers
    np.testing.assert_allclose(jeffrey.predict(soft).p, 0.7 * a.p + 0.3 * b.p, atol=1e-9)
    # virtual evidence: the mixture weighted by the KB's own P(shape | rest) times the scores
    atoms = [virtual.model.space.names[virtual._index["shape"][k]] for k in range(2)]
    ev = virtual._evidence([virtual._observed(Labels(rest))], [[]])
    prior = virtual.compiled.query_batch(ev, virtual.compiled.queries(atoms), closed_world=False)[0]
    w = prior * np.array([0.7, 0.3])
    w /= w.sum()
    np.testing.assert_allclose(virtual.predict(soft).p, w[0] * a.p + w[1] * b.p, atol=1e-9)
    # two scored attributes: still inside the hull of the four certain answers
    materials = jeffrey.vocabulary["material"][:2]
    corners = [
        jeffrey.predict(Labels.certain({"shape": s, "material": m, "category": "crockery"})).p
        for s in shapes
        for m in materials
    ]
    two = jeffrey.predict(
        Labels(
            {
                "shape": {shapes[0]: 0.6, shapes[1]: 0.4},
                "material": {materials[0]: 0.2, materials[1]: 0.8},
                "category": {"crockery": 1.0},
            }
        )
    ).p
    assert np.all(two >= np.min(corners, axis=0) - 1e-9)
    assert np.all(two <= np.max(corners, axis=0) + 1e-9)
    check_ga(jeffrey.predict(soft))


@pytest.mark.skipif("svm_kb" not in REGISTRIES["reasoner"], reason="svm_kb absent")
def test_svm_kb_takes_soft_labels(worlds) -> None:
    reasoner = REGISTRIES["reasoner"].build("svm_kb", sigma_grid=[])
    reasoner.fit(worlds, ["shape", "material"], np.random.default_rng(0))
    shapes = reasoner.vocabulary["shape"][:2]
    check_ga(reasoner.predict(Labels({"shape": {shapes[0]: 0.5, shapes[1]: 0.5}})))
