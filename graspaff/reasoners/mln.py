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
zero-mean Gaussian prior (``prior_sigma``), L-BFGS, closed world, on the training worlds whose
region is 1-3 (the four noisy-region worlds of the authors' data are left out of the MLN).

Inference is exact, by the engine's compiled batch query (``graspaff.mln.compile_mln``,
``CompiledModel.query_batch`` of ``hasAffordance(x,?a) ^ graspRegion(x,?g)``): the attribute
blocks are evidence, so the ground network reduces to the affordance and region blocks
(|A|·|R| = 39 states on the authors' data).  An attribute that is not observed is left unknown
and summed out by the engine; so is an observed value the training worlds never showed (it has
no formula).  Scored labels (a perception stage's distributions) are reduced to each
attribute's best value.

``p[a, r]`` is P(hasAffordance(x,a) ^ graspRegion(x,r) | evidence), ``p_affordance[a]`` the
marginal P(hasAffordance(x,a) | evidence).  The explanation lists the ground formulas that
contribute most to the most probable pair: ``w_f · (n_f(top) − E[n_f])``, the formula's share of
the log-odds of the top pair against the posterior average.
"""

from __future__ import annotations

import itertools
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field

import numpy as np

from graspaff.data import PREDICATES
from graspaff.mln import MLN, CompiledModel, Database, compile_mln, learn
from graspaff.mln.ground import GroundModel
from graspaff.mln.infer.network import QuerySet
from graspaff.reasoners.common import (
    FloatArray,
    ReasonerError,
    affordances_of,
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

    prior_sigma: float = 1.0  # std of the zero-mean Gaussian prior on every weight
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


class MLNReasoner:
    """See the module docstring."""

    name = "mln"

    def __init__(self, config: MLNConfig) -> None:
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

    # -- hooks for a KB with more evidence (svm_kb) ----------------------------------------
    def _extra_declarations(self) -> list[str]:
        return []

    def _extra_formulas(self) -> list[str]:
        return []

    def _extra_train_atoms(self, worlds: Sequence[World]) -> list[list[str]]:
        return [[] for _ in worlds]

    def _extra_query_atoms(self, values: Sequence[Mapping[str, str]]) -> list[list[str]]:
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
        del rng  # BPLL with L-BFGS from zero weights is deterministic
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
        mln = MLN.from_text(text, source=f"<{self.name} templates>")
        self.mln = learn(
            mln,
            databases,
            method=self.config.method,
            prior_sigma=self.config.prior_sigma,
            maxiter=self.config.maxiter,
        )
        self.compiled = compile_mln(self.mln, self.mln.domains)
        self.model = self.compiled.ground
        space = self.model.space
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
        joint = np.clip(joint[:, self._query_order], 0.0, 1.0)
        shape = (len(self.affordances), len(self.regions))
        out = []
        for i in range(len(labels)):
            p = joint[i].reshape(shape)
            why = self._explain(evidence[i], joint[i]) if explain else ()
            out.append(
                GraspAffordance(
                    self.affordances, self.regions, p, np.clip(p.sum(axis=1), 0.0, 1.0), why
                )
            )
        return out

    def _observed(self, labels: Labels) -> dict[str, str]:
        """Each observed attribute's best value; a value never seen in training is dropped (the
        attribute is then summed out like an unobserved one)."""
        observed = {}
        for x in self.attributes:
            scores = labels.scores.get(x)
            if scores and max(scores.values()) > 0:
                best = labels.best(x)
                if best in self.vocabulary[x]:
                    observed[x] = best
        return observed

    def _evidence(
        self, values: Sequence[Mapping[str, str]], extra: Sequence[Sequence[str]]
    ) -> FloatArray:
        """Evidence matrix for the engine: observed blocks one-hot, everything else unknown
        (NaN) except the extra atoms' predicates, whose unlisted atoms are false."""
        assert self.model is not None
        space = self.model.space
        ev = np.full((len(values), space.n_atoms), np.nan)
        extra_preds = {text[: text.index("(")] for row in extra for text in row}
        for pred in extra_preds:
            ev[:, space.predicate_atoms(pred)] = 0.0
        for i, v in enumerate(values):
            for x, value in v.items():
                block = self._index[x]
                ev[i, block] = 0.0
                ev[i, block[self.vocabulary[x].index(value)]] = 1.0
            for text in extra[i]:
                pred, args = text[: text.index("(")], text[text.index("(") + 1 : -1].split(",")
                ev[i, space.atom_index(pred, args)] = 1.0
        return ev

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
