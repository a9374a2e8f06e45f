"""``mln``: the paper's knowledge base, a Markov logic network on :mod:`graspaff.mln`.

Model.  One object ``x`` per world.  Every predicate's value argument is declared functional
(``hasShape(cluster,shape!)`` ... ``hasAffordance(cluster,affordance!)``,
``graspRegion(cluster,region!)``): an object has one shape, one affordance per judgement, one
region.  Only the predicates of the feature set are declared.  The formula templates follow the
paper's schema (hS ∧ hT ∧ hM ⇒ hA, ..., hC ⇒ hA, hA ⇒ gR) but with few atoms per formula, so that
they generalise to object signatures never seen in training (the authors' two five-atom
templates cannot):

- ``hasAffordance(?c,+?a)`` and ``graspRegion(?c,+?g)``: the priors;
- ``<attribute>(?c,+?v) ^ hasAffordance(?c,+?a)`` for every attribute of the feature set;
- ``<attr1>(?c,+?v) ^ <attr2>(?c,+?w) ^ hasAffordance(?c,+?a)`` for the configured pairs
  (default: category with location);
- ``hasAffordance(?c,+?a) ^ graspRegion(?c,+?g)``: which region serves which affordance;
- ``<attribute>(?c,+?v) ^ hasAffordance(?c,+?a) ^ graspRegion(?c,+?g)`` for the configured
  region attributes (default: shape, material, category).

Formulas are written as conjunctions (log-linear potentials, pracmln's own style of learnt
files); with functional blocks and the attributes observed, ``A ⇒ B`` and ``A ^ B`` differ by
terms that do not depend on the query.  The templates are generated as pracmln-format ``.mln``
text (:func:`template_text`) and expanded by the engine.

Learning: blockwise pseudo-log-likelihood (BPLL, every functional block given the rest) with a
zero-mean Gaussian prior, L-BFGS, closed world, on the training worlds whose region is 1-3 (the
four noisy-region worlds of the authors' data are left out of the MLN).  The model is grounded
once (``graspaff.mln.compile_mln``) and its BPLL objective (``graspaff.mln.learn.pll_problem``)
is built once; the fit is the same optimisation as :func:`graspaff.mln.learn` (weights equal to
it), with identical worlds merged.  The prior's std is ``prior_sigma``, or, when ``sigma_grid``
is given, the grid value with the best mean held-out score (``cv_metric``: affordance ROC AUC,
or log P(a | x)) over ``cv_folds`` folds of the *training* worlds grouped by signature (so every
held-out signature is unseen, as in the zero-shot protocol).  The folds reuse the one BPLL
objective with the held-out worlds' multiplicities set to 0, so the search costs a few L-BFGS
runs, not a grounding each.

Inference is exact, by the engine's compiled batch query
(``CompiledModel.query_batch`` of ``hasAffordance(x,?a) ^ graspRegion(x,?g)``): the attribute
blocks are evidence, so the ground network reduces to the affordance and region blocks
(|A|·|R| = 39 states on the authors' data).  An attribute that is not observed is left unknown
and summed out by the engine; so is an observed value the training worlds never showed (it has
no formula).

Scored labels (a perception stage's distributions) are soft evidence, ``soft_evidence``:

- ``virtual`` (default) and ``jeffrey`` are described below; ``virtual`` is one exact engine
  query (0.08 s for scores over every value of all five attributes), while ``jeffrey``
  tabulates the product of the scores' supports (about 60 s for the same dense scores, fast
  when one or two attributes are scored).
- ``jeffrey``: Jeffrey's rule.  The scores are the posterior of each attribute given
  the image; P(a, r | image) = Σ_v Q(v) P(a, r | v, rest) where Q is the KB's own distribution of
  the scored attributes' values given the rest of the evidence, rescaled (iterative proportional
  fitting) until each scored attribute's marginal equals its scores.  With one scored attribute
  this is exactly the mixture Σ_v p(v) P(a, r | v, rest).  One exact engine query per set of
  scored attributes gives the table P(v, a, r | rest) over the scores' support.
- ``virtual``: Pearl's virtual evidence: the scores are likelihoods, the block gets the factor
  p(v).  The engine's soft evidence ``q`` on an atom is the unit factor ``log(q / (1 − q))``, so
  the reasoner passes ``q = p / (1 + p)``; the answer is the mixture weighted by
  P_KB(v | rest) · p(v).
- ``best``: the best value only, as a certain label (the old behaviour).

A label with one positive score is hard evidence in every mode, so certain labels give the same
answer in all three.

``p[a, r]`` is P(hasAffordance(x,a) ^ graspRegion(x,r) | evidence), ``p_affordance[a]`` the
marginal P(hasAffordance(x,a) | evidence).  The explanation lists the ground formulas that
contribute most to the most probable pair: ``w_f · (n_f(top) − E[n_f])``, the formula's share of
the log-odds of the top pair against the posterior average.
"""

from __future__ import annotations

import dataclasses
import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from graspaff.data import PREDICATES
from graspaff.mln import MLN, CompiledModel, Database, Formula, compile_mln
from graspaff.mln.ground import GroundModel
from graspaff.mln.infer.network import QuerySet
from graspaff.mln.learn import PLLProblem, pll_problem, single_threaded_blas
from graspaff.reasoners.common import (
    FloatArray,
    ReasonerError,
    affordances_of,
    mean_affordance_auc,
    parse_region,
)
from graspaff.types import GraspAffordance, Labels, World

OBJECT = "x"
#: Domain of each attribute's value argument (the authors' names).
DOMAINS: Mapping[str, str] = {
    "shape": "shape",
    "material": "material",
    "texture": "texture",
    "category": "category",
    "location": "environment",
    "affordance": "affordance",
    "region": "region",
}
_VARS: Mapping[str, str] = {
    "shape": "?s",
    "material": "?m",
    "texture": "?t",
    "category": "?k",
    "location": "?e",
    "affordance": "?a",
    "region": "?g",
}


@dataclass
class MLNConfig:
    """``+reasoner=mln``: the formula set, the prior, the learner."""

    prior_sigma: float = 1.0  # std of the zero-mean Gaussian prior when sigma_grid is empty
    # candidate prior stds, chosen in fit by signature-grouped cross-validation on the training
    # worlds only (e.g. [0.5, 1, 2, 4, 16]); [] (default) = prior_sigma.  Off by default: on the
    # design seeds 100-109 it did not beat the fixed std (docs/results.md).
    sigma_grid: list[float] = field(default_factory=list)
    cv_folds: int = 4
    cv_metric: str = "auc"  # auc (mean one-vs-rest affordance AUC) | loglik (mean log P(a | x))
    soft_evidence: str = "virtual"  # virtual | jeffrey | best: how scored labels enter
    method: str = "bpll"  # bpll | pll
    maxiter: int = 500
    affordance_pairs: list[list[str]] = field(default_factory=lambda: [["category", "location"]])
    region_attributes: list[str] = field(default_factory=lambda: ["shape", "material", "category"])
    extra_formulas: list[str] = field(default_factory=list)  # more templates, pracmln syntax
    explain_top: int = 6


def atom(attribute: str, value: str | None = None) -> str:
    """``hasShape(?c,+?s)`` (template) or ``hasShape(x,cube)`` (ground)."""
    pred = PREDICATES[attribute]
    if value is None:
        return f"{pred}(?c,+{_VARS[attribute]})"
    return f"{pred}({OBJECT},{value})"


def declarations(attributes: Sequence[str]) -> list[str]:
    return [
        f"{PREDICATES[a]}(cluster,{DOMAINS[a]}!)" for a in (*attributes, "affordance", "region")
    ]


def template_text(
    attributes: Sequence[str],
    affordance_pairs: Sequence[Sequence[str]] = (("category", "location"),),
    region_attributes: Sequence[str] = ("shape", "material", "category"),
    extra: Sequence[str] = (),
    extra_declarations: Sequence[str] = (),
) -> str:
    """The pracmln ``.mln`` text of the formula templates for a feature set (zero weights)."""
    present = set(attributes)
    a, g = atom("affordance"), atom("region")
    formulas = [a, g]
    formulas += [f"{atom(x)} ^ {a}" for x in attributes]
    for pair in affordance_pairs:
        if len(pair) != 2 or pair[0] == pair[1]:
            raise ReasonerError(f"mln: an affordance pair names two attributes, got {list(pair)}")
        if set(pair) <= present:
            formulas.append(f"{atom(pair[0])} ^ {atom(pair[1])} ^ {a}")
    formulas.append(f"{a} ^ {g}")
    formulas += [f"{atom(x)} ^ {a} ^ {g}" for x in region_attributes if x in present]
    lines = [
        "// predicate declarations",
        *declarations(attributes),
        *extra_declarations,
        "",
        "// formulas (templates over the training worlds' constants)",
    ]
    lines += [f"0 {f}" for f in (*formulas, *extra)]
    return "\n".join(lines) + "\n"


def world_atoms(world: World, attributes: Sequence[str]) -> list[str]:
    region = parse_region(world.region)
    assert region is not None
    return [
        *(atom(x, world.values[x]) for x in attributes),
        atom("affordance", world.affordance),
        atom("region", str(region)),
    ]


def _outer(factors: Sequence[FloatArray]) -> FloatArray:
    """``out[b, i, j, ...] = f0[b, i] · f1[b, j] · ...`` for per-row factors ``f_k[b, n_k]``."""
    out = factors[0]
    for f in factors[1:]:
        out = out[..., None] * f.reshape(f.shape[0], *([1] * (out.ndim - 1)), f.shape[1])
    return out


class MLNReasoner:
    """See the module docstring."""

    name = "mln"

    def __init__(self, config: MLNConfig) -> None:
        if config.soft_evidence not in ("jeffrey", "virtual", "best"):
            raise ReasonerError(
                f"mln: soft_evidence must be jeffrey, virtual or best, got {config.soft_evidence!r}"
            )
        if any(not s > 0 for s in config.sigma_grid):
            raise ReasonerError(f"mln: sigma_grid values must be positive: {config.sigma_grid}")
        if config.cv_metric not in ("auc", "loglik"):
            raise ReasonerError(f"mln: cv_metric must be auc or loglik, got {config.cv_metric!r}")
        if config.method not in ("bpll", "pll"):
            raise ReasonerError(f"mln: method must be bpll or pll, got {config.method!r}")
        if not config.prior_sigma > 0:
            raise ReasonerError(f"mln: prior_sigma must be positive, got {config.prior_sigma}")
        self.config = config
        self.attributes: tuple[str, ...] = ()
        self.affordances: tuple[str, ...] = ()
        self.regions: tuple[int, ...] = ()
        self.vocabulary: dict[str, tuple[str, ...]] = {}
        self.mln: MLN | None = None
        self.model: GroundModel | None = None
        self.compiled: CompiledModel | None = None
        self._queries: QuerySet | None = None
        self._query_order: np.ndarray = np.zeros(0, dtype=int)
        self._index: dict[str, list[int]] = {}
        self.prior_sigma = config.prior_sigma  # the std used by the last fit
        self.cv_scores: dict[float, float] = {}  # the last fit's mean held-out AUC per std

    # -- hooks for a KB with more evidence (svm_kb) ----------------------------------------
    def _extra_declarations(self) -> list[str]:
        return []

    def _extra_formulas(self) -> list[str]:
        return []

    def _extra_train_atoms(self, worlds: Sequence[World]) -> list[list[str]]:
        return [[] for _ in worlds]

    def _extra_query_atoms(
        self, values: Sequence[Mapping[str, Mapping[str, float]]]
    ) -> list[list[str]]:
        return [[] for _ in values]

    # -- fitting ---------------------------------------------------------------------------
    def templates(self, attributes: Sequence[str]) -> str:
        c = self.config
        return template_text(
            attributes,
            c.affordance_pairs,
            c.region_attributes,
            [*c.extra_formulas, *self._extra_formulas()],
            self._extra_declarations(),
        )

    def fit(
        self, worlds: Sequence[World], attributes: Sequence[str], rng: np.random.Generator
    ) -> None:
        del rng  # BPLL with L-BFGS from zero weights and GroupKFold are deterministic
        if not attributes:
            raise ReasonerError("mln: a feature set needs at least one attribute")
        clean = [w for w in worlds if parse_region(w.region) is not None]
        if not clean:
            raise ReasonerError("mln: no training world has a region 1-3")
        self.attributes = tuple(attributes)
        self.affordances = affordances_of(clean)
        self.regions = tuple(sorted({r for w in clean if (r := parse_region(w.region))}))
        self.vocabulary = {x: tuple(sorted({w.values[x] for w in clean})) for x in attributes}
        self._before_fit(clean)
        text = self.templates(attributes)
        extra = self._extra_train_atoms(clean)
        databases = [
            Database.from_atoms(world_atoms(w, attributes) + more)
            for w, more in zip(clean, extra, strict=True)
        ]
        templates = MLN.from_text(text, source=f"<{self.name} templates>")
        domains = templates.collect_domains(databases)
        # ground once: the compiled model's ground network serves learning (BPLL/PLL objective of
        # graspaff.mln.learn), cross-validation and inference
        self.compiled = compile_mln(templates, domains)
        self.model = model = self.compiled.ground
        space = model.space
        self._index = {
            x: [space.atom_index(PREDICATES[x], (OBJECT, v)) for v in self.vocabulary[x]]
            for x in self.attributes
        }
        self._index["affordance"] = [
            space.atom_index(PREDICATES["affordance"], (OBJECT, a)) for a in self.affordances
        ]
        self._index["region"] = [
            space.atom_index(PREDICATES["region"], (OBJECT, str(r))) for r in self.regions
        ]
        query = f"{atom('affordance')} ^ {atom('region')}".replace("+", "").replace("?c", OBJECT)
        queries = self.compiled.queries(query)
        names = [
            f"{PREDICATES['affordance']}({OBJECT},{a}) ^ {PREDICATES['region']}({OBJECT},{r})"
            for a in self.affordances
            for r in self.regions
        ]
        self._queries = queries
        self._query_order = np.array([queries.names.index(n) for n in names])

        evidence = space.evidence_matrix(databases)
        if ((evidence > 0) & (evidence < 1)).any():
            raise ReasonerError(f"{self.name}: soft evidence in training worlds")
        truth = np.nan_to_num(evidence, nan=0.0) > 0.5
        unique, inverse = np.unique(truth, axis=0, return_inverse=True)
        inverse = inverse.ravel()
        blocks = space.blocks if self.config.method == "bpll" else space.binary_blocks
        problem = pll_problem(model, unique, blocks)
        initial = model.weights.copy()  # the templates' weights (#fixweight and hard ones kept)
        sigma, self.cv_scores = self._select_sigma(problem, clean, truth, inverse, initial)
        self.prior_sigma = sigma
        counts = np.bincount(inverse, minlength=len(unique)).astype(float)
        weights = self._learn_weights(problem, counts, sigma, initial)
        model.weights = weights
        self.mln = templates.copy(
            formulas=[
                Formula(f.body, float(w), f.fixweight)
                for f, w in zip(model.formulas, weights, strict=True)
            ],
            domains=domains,
        )
        self.compiled.mln = self.mln

    def _learn_weights(
        self, problem: PLLProblem, counts: FloatArray, sigma: float, start: FloatArray
    ) -> FloatArray:
        """(B)PLL + Gaussian prior by L-BFGS-B, as :func:`graspaff.mln.learn`, for worlds counted
        ``counts`` times (a fold's training worlds: the others count 0)."""
        assert self.model is not None
        weighted = dataclasses.replace(problem, multiplicity=counts)
        free = ~self.model.fixed
        base = np.where(self.model.hard, 0.0, start)
        inv_var = 1.0 / sigma**2

        def fun(theta: FloatArray) -> tuple[float, FloatArray]:
            full = base.copy()
            full[free] = theta
            value, grad = weighted.objective(full)
            return value + 0.5 * inv_var * float(theta @ theta), grad[free] + inv_var * theta

        out = base.copy()
        if free.any():
            from scipy import optimize

            with single_threaded_blas():
                result = optimize.minimize(
                    fun,
                    base[free],
                    jac=True,
                    method="L-BFGS-B",
                    options={"maxiter": self.config.maxiter, "ftol": 1e-7, "gtol": 1e-6},
                )
            out[free] = result.x
        return np.where(self.model.hard, start, out)

    def _select_sigma(
        self,
        problem: PLLProblem,
        worlds: Sequence[World],
        truth: np.ndarray,
        inverse: np.ndarray,
        initial: FloatArray,
    ) -> tuple[float, dict[float, float]]:
        """The prior std of ``sigma_grid`` with the best mean held-out affordance AUC over
        ``cv_folds`` folds grouped by object signature (so every held-out signature is unseen,
        as in the zero-shot protocol).  Training worlds only; ties go to the smaller std."""
        c = self.config
        grid = sorted({float(s) for s in c.sigma_grid})
        groups = np.array(["|".join(w.signature()) for w in worlds])
        n_groups = len(set(groups.tolist()))
        if len(grid) <= 1 or n_groups < 2 or c.cv_folds < 2:
            return (grid[0] if grid else float(c.prior_sigma)), {}
        assert self.model is not None
        scores: dict[float, list[float]] = {s: [] for s in grid}
        from sklearn.model_selection import GroupKFold

        folds = GroupKFold(n_splits=min(c.cv_folds, n_groups))
        for train, test in folds.split(truth, groups=groups):
            counts = np.bincount(inverse[train], minlength=len(problem.multiplicity))
            evidence, known = self._held_out_evidence(truth, train, test, worlds)
            held = [worlds[i].affordance for i in test]
            theta = initial
            for sigma in grid:  # ascending: warm start from the stronger prior's solution
                theta = self._learn_weights(problem, counts.astype(float), sigma, theta)
                self.model.weights = theta
                assert self.compiled is not None and self._queries is not None
                joint = self.compiled.query_batch(evidence, self._queries, closed_world=False)
                p = joint[:, self._query_order].reshape(len(test), len(self.affordances), -1)
                p_aff = p.sum(axis=2)
                if c.cv_metric == "loglik":
                    truth_idx = [self.affordances.index(a) for a in held]
                    picked = p_aff[np.arange(len(test)), truth_idx]
                    scores[sigma].append(float(np.mean(np.log(np.maximum(picked, 1e-12)))))
                    continue
                auc, per = mean_affordance_auc(
                    held, [self.affordances[k] for k in known], p_aff[:, known]
                )
                if per:
                    scores[sigma].append(auc)
        mean = {s: float(np.mean(v)) if v else float("nan") for s, v in scores.items()}
        valid = {s: m for s, m in mean.items() if np.isfinite(m)}
        if not valid:
            return float(c.prior_sigma), mean
        best = max(valid.values())
        return min(s for s, m in valid.items() if m >= best - 1e-12), mean

    def _held_out_evidence(
        self,
        truth: np.ndarray,
        train: np.ndarray,
        test: np.ndarray,
        worlds: Sequence[World],
    ) -> tuple[FloatArray, np.ndarray]:
        """Evidence of a fold's held-out worlds as :meth:`predict` would build it for a reasoner
        fitted on the fold's training worlds: affordance and region hidden (values the fold never
        showed are false), attribute values the fold never showed unobserved (summed out over
        the fold's values), the rest of the world (extra evidence) as it is."""
        ev = truth[test].astype(float)
        for x in (*self.attributes, "affordance", "region"):
            if x == "affordance":
                seen = {worlds[i].affordance for i in train}
                values: Sequence[str] = self.affordances
            elif x == "region":
                seen = {worlds[i].region for i in train}
                values = [str(r) for r in self.regions]
            else:
                seen = {worlds[i].values[x] for i in train}
                values = self.vocabulary[x]
            block = np.array(self._index[x])
            unseen = np.array([v not in seen for v in values])
            if x in ("affordance", "region"):
                ev[:, block] = np.nan
            else:
                rows = np.array(
                    [k for k, i in enumerate(test) if worlds[i].values[x] not in seen], dtype=int
                )
                ev[np.ix_(rows, block)] = np.nan
            ev[:, block[unseen]] = 0.0
        known = np.array([a in {worlds[i].affordance for i in train} for a in self.affordances])
        return ev, np.flatnonzero(known)

    def _before_fit(self, worlds: Sequence[World]) -> None:
        """Hook: fit whatever the extra evidence needs (svm_kb's ranking SVM)."""

    # -- inference -------------------------------------------------------------------------
    def predict(self, labels: Labels) -> GraspAffordance:
        return self.predict_batch([labels], explain=True)[0]

    def predict_batch(
        self, labels: Sequence[Labels], explain: bool = False
    ) -> list[GraspAffordance]:
        """GA_r for every labels; ``explain`` adds the explanation (one more grounding each)."""
        if self.compiled is None or self.mln is None or self._queries is None:
            raise ReasonerError(f"{self.name}: predict before fit")
        values = [self._observed(lab) for lab in labels]
        evidence = self._evidence(values, self._extra_query_atoms(values))
        joint = self.compiled.query_batch(evidence, self._queries, closed_world=False)
        joint = joint[:, self._query_order]
        if self.config.soft_evidence == "jeffrey":
            joint = self._jeffrey(evidence, values, joint)
        joint = np.clip(joint, 0.0, 1.0)
        shape = (len(self.affordances), len(self.regions))
        out = []
        for i in range(len(labels)):
            p = joint[i].reshape(shape)
            why = (
                self._explain(self._best_world(evidence[i], values[i]), joint[i]) if explain else ()
            )
            out.append(
                GraspAffordance(
                    self.affordances, self.regions, p, np.clip(p.sum(axis=1), 0.0, 1.0), why
                )
            )
        return out

    def _observed(self, labels: Labels) -> dict[str, dict[str, float]]:
        """Each observed attribute's scores over the training vocabulary, normalised to sum 1
        (a value never seen in training is dropped; an attribute left with no positive score
        is unobserved and summed out).  ``soft_evidence=best`` keeps only the best value, as a
        certain label."""
        observed: dict[str, dict[str, float]] = {}
        for x in self.attributes:
            scores = labels.scores.get(x)
            if not scores or max(scores.values()) <= 0:
                continue
            if self.config.soft_evidence == "best":
                best = labels.best(x)
                if best in self.vocabulary[x]:
                    observed[x] = {best: 1.0}
                continue
            kept = {v: float(p) for v, p in scores.items() if v in self.vocabulary[x] and p > 0}
            total = sum(kept.values())
            if total > 0:
                observed[x] = {v: p / total for v, p in kept.items()}
        return observed

    def _evidence(
        self, values: Sequence[Mapping[str, Mapping[str, float]]], extra: Sequence[Sequence[str]]
    ) -> FloatArray:
        """Evidence matrix for the engine: unobserved blocks unknown (NaN), everything else
        unknown too except the extra atoms' predicates, whose unlisted atoms are false.

        An observed attribute with one value is hard evidence (one-hot).  Scores over several
        values are *virtual evidence*: the engine turns soft evidence ``q`` on an atom into a
        unit factor of weight ``log(q / (1 − q))``, so ``q = p / (1 + p)`` gives the block the
        factor ``p`` (the likelihood ratio of the scores); values with score 0 are false."""
        assert self.model is not None
        space = self.model.space
        ev = np.full((len(values), space.n_atoms), np.nan)
        extra_preds = {text[: text.index("(")] for row in extra for text in row}
        for pred in extra_preds:
            ev[:, space.predicate_atoms(pred)] = 0.0
        for i, v in enumerate(values):
            for x, scores in v.items():
                block = self._index[x]
                vocab = self.vocabulary[x]
                p = np.array([scores.get(value, 0.0) for value in vocab])
                if (p > 0).sum() == 1:
                    ev[i, block] = (p > 0).astype(float)
                else:
                    ev[i, block] = p / (1.0 + p)
            for text in extra[i]:
                pred, args = text[: text.index("(")], text[text.index("(") + 1 : -1].split(",")
                ev[i, space.atom_index(pred, args)] = 1.0
        return ev

    def _jeffrey(
        self,
        evidence: FloatArray,
        values: Sequence[Mapping[str, Mapping[str, float]]],
        joint: FloatArray,
        iterations: int = 1000,
        tol: float = 1e-10,
    ) -> FloatArray:
        """``joint`` with the rows that have scored attributes answered by Jeffrey's rule: the
        posterior over the scored attributes' values is the KB's, reweighted until each scored
        attribute's marginal equals its scores (iterative proportional fitting, exact after one
        step when one attribute is scored); then
        ``P(a, r) = Σ_v Q(v) P(a, r | v, rest)``.  One exact engine query per set of scored
        attributes gives the table ``P(v, a, r | rest)`` over the scores' support; the fitting
        is done on that table."""
        assert self.compiled is not None
        out = joint.copy()
        groups: dict[tuple[str, ...], list[int]] = {}
        for i, v in enumerate(values):
            scored = tuple(x for x in self.attributes if len(v.get(x, {})) > 1)
            if scored:
                groups.setdefault(scored, []).append(i)
        n_a, n_r = len(self.affordances), len(self.regions)
        chunks = []
        for scored, rows in groups.items():  # bound the table: rows × support × |A| × |R|
            size = n_a * n_r
            for x in scored:
                size *= len({u for i in rows for u in values[i][x]})
            step = max(1, 2_000_000 // size)
            chunks += [(scored, rows[k : k + step]) for k in range(0, len(rows), step)]
        for scored, rows in chunks:
            support = [
                [u for u in self.vocabulary[x] if any(u in values[i][x] for i in rows)]
                for x in scored
            ]
            ev = evidence[rows].copy()
            for x in scored:  # the support is hidden (no factor), the rest false
                block = self._index[x]
                for k, i in enumerate(rows):
                    ev[k, block] = [
                        np.nan if u in values[i][x] else 0.0 for u in self.vocabulary[x]
                    ]
            atoms = [
                [
                    *(
                        self._index[x][self.vocabulary[x].index(u)]
                        for x, u in zip(scored, combo, strict=True)
                    ),
                    self._index["affordance"][a],
                    self._index["region"][r],
                ]
                for combo in itertools.product(*support)
                for a in range(n_a)
                for r in range(n_r)
            ]
            queries = QuerySet(
                [str(q) for q in range(len(atoms))],
                np.array(atoms, dtype=np.int64),
                np.ones((len(atoms), len(scored) + 2), dtype=bool),
                frozenset(PREDICATES[x] for x in (*scored, "affordance", "region")),
                np.zeros(len(atoms), dtype=bool),
            )
            dims = [len(u) for u in support]
            table = self.compiled.query_batch(ev, queries, closed_world=False)
            table = table.reshape(len(rows), *dims, n_a, n_r)
            mass = table.sum(axis=(-2, -1))  # P(v | rest) over the support
            target = [
                np.array([[values[i][x].get(u, 0.0) for u in sup] for i in rows])
                for x, sup in zip(scored, support, strict=True)
            ]
            lam = [np.ones_like(t) for t in target]
            axes = tuple(range(1, len(dims) + 1))

            for _ in range(iterations):
                worst = 0.0
                for j in range(len(scored)):
                    q = mass * _outer(lam)
                    q = q / np.maximum(q.sum(axis=axes, keepdims=True), 1e-300)
                    marg = q.sum(axis=tuple(a for a in axes if a != j + 1))
                    worst = max(worst, float(np.abs(marg - target[j]).max()))
                    lam[j] = np.where(
                        target[j] > 0, lam[j] * target[j] / np.maximum(marg, 1e-300), 0.0
                    )
                    lam[j] = lam[j] / np.maximum(lam[j].max(axis=1, keepdims=True), 1e-300)
                if worst < tol:
                    break
            f = _outer(lam)
            z = np.maximum((mass * f).sum(axis=axes), 1e-300)
            pair = (table * f[..., None, None]).sum(axis=axes) / z[:, None, None]
            out[rows] = pair.reshape(len(rows), n_a * n_r)
        return out

    def _best_world(
        self, evidence: FloatArray, values: Mapping[str, Mapping[str, float]]
    ) -> FloatArray:
        """``evidence`` with every scored attribute set to its best value (for the explanation)."""
        out = evidence.copy()
        for x, scores in values.items():
            block = self._index[x]
            out[block] = 0.0
            out[block[self.vocabulary[x].index(max(scores, key=scores.__getitem__))]] = 1.0
        return out

    def _explain(self, evidence: FloatArray, joint: FloatArray) -> tuple[tuple[str, float], ...]:
        """The ground formulas contributing most to the top pair: ``w·(n(top) − E[n])`` over the
        (affordance, region) worlds of the observed evidence (hidden attributes left out)."""
        assert self.model is not None and self.mln is not None
        k = self.config.explain_top
        if k <= 0:
            return ()
        n_a, n_r = len(self.affordances), len(self.regions)
        worlds = np.repeat(np.nan_to_num(evidence, nan=0.0)[None] > 0.5, n_a * n_r, axis=0)
        for s, (a, r) in enumerate(itertools.product(range(n_a), range(n_r))):
            worlds[s, self._index["affordance"][a]] = True
            worlds[s, self._index["region"][r]] = True
        counts = self.model.counts(worlds)
        prob = joint / max(float(joint.sum()), 1e-300)
        top = int(np.argmax(prob))
        weights = self.model.weights
        contribution = weights * (counts[top] - prob @ counts)
        order = np.argsort(-contribution)[:k]
        return tuple(
            (
                f"{weights[f]:+.3f}  {self.mln.format(self.model.formulas[f])}",
                float(contribution[f]),
            )
            for f in order
            if contribution[f] > 1e-9
        )
