"""Evolution strategies, ask/tell from NumPy: ``R1ES`` (R1-ES with optional RPSA
population-size control, pycma's options), and ``ES`` (any registered kind, with or
without RPSA) with a class per kind."""

from __future__ import annotations

import secrets
from typing import Any, Callable, NamedTuple

import numpy as np

from . import _core


def entropy_seed() -> int:
    """A seed drawn from the operating system's entropy (``secrets``), in
    [0, 2**63): what ``seed=None`` stands for. It fits every seed rpsa takes,
    a run's ``config.toml`` included."""
    return secrets.randbits(63)


class _Default:
    """A keyword's default that an explicit argument can be told from; it
    shows in ``help()`` as ``shown``, else as its value."""

    def __init__(self, value, shown: str | None = None):
        self.value = value
        self.shown = shown

    def __repr__(self) -> str:
        return self.shown if self.shown is not None else repr(self.value)


_SEED_DEFAULT = _Default(0)

# pycma's option names (``inopts``) that mean here what they mean there.
_PYCMA_STOP = ("ftarget", "maxfevals", "maxiter")
# R1ES's own ``options`` keys, also taken in ``inopts``.
_OWN_OPTIONS = ("tolsigma", "c_cov", "c", "c_s", "q_star", "d_sigma", "weights", "threads")
_INOPTS = ("popsize", "seed", *_PYCMA_STOP, "verbose", *_OWN_OPTIONS)


def _count(name: str, v):
    """pycma takes counts as floats too (``1e5``, ``inf``): an integral float
    is that int, inf is no limit (None)."""
    if isinstance(v, (float, np.floating)):
        if v == float("inf"):
            return None
        if float(v).is_integer() and v >= 0:
            return int(v)
        raise ValueError(f"inopts {name} = {v!r}: expected a whole number >= 0 (or inf)")
    if isinstance(v, str):
        raise ValueError(
            f"inopts {name} = {v!r}: pycma's expressions in strings are not evaluated; "
            "give a number"
        )
    return v


def _from_inopts(inopts: dict) -> tuple[dict, dict]:
    """pycma's ``inopts`` as (R1ES keywords, R1ES options); unknown names are
    a ValueError naming them."""
    kw: dict[str, Any] = {}
    opts: dict[str, Any] = {}
    for key, v in inopts.items():
        name = key.lower() if isinstance(key, str) else key
        if name not in _INOPTS:
            raise ValueError(
                f"inopts: unknown option {key!r}; rpsa.R1ES takes pycma's "
                f"{', '.join(('popsize', 'seed', *_PYCMA_STOP, 'verbose'))} and its own "
                f"{', '.join(_OWN_OPTIONS)}"
            )
        if name == "popsize":
            kw["popsize"] = _count(key, v)
        elif name == "seed":
            # pycma's "time" (its default) and None: a seed from OS entropy.
            kw["seed"] = None if (v is None or v == "time") else v
        elif name == "verbose":
            if v is not None and v > 0:
                raise ValueError(
                    f"inopts verbose = {v!r}: rpsa.R1ES prints nothing; read es.result and "
                    "es.stop() instead, or give verbose <= 0"
                )
        elif name in ("maxfevals", "maxiter"):
            c = _count(key, v)
            if c is not None:
                opts[name] = c
        else:
            opts[name] = v
    return kw, opts


class Result(NamedTuple):
    """What ``R1ES.result`` and ``fmin`` return (pycma's ``result`` fields first)."""

    xbest: np.ndarray | None
    fbest: float | None
    evaluations: int
    iterations: int
    xfavorite: np.ndarray
    sigma: float
    popsize: int
    stop: dict
    seed: int
    """The seed of the run (the one drawn, for ``seed=None``)."""


class R1ES(_core.R1ES):
    """R1-ES (Li & Zhang 2018), optionally with RPSA population-size control,
    minimising, with pycma's ask/tell::

        es = rpsa.R1ES(x0, sigma0, popsize=None, rpsa=False, seed=0)
        es = rpsa.R1ES(x0, sigma0, {"popsize": 12, "seed": 3})   # pycma's inopts
        while not es.stop():
            X = es.ask()                      # (popsize, n) float64, a new array
            es.tell(X, [f(x) for x in X])     # smaller is better
        es.result.xbest, es.result.fbest

    Arguments:

    - ``x0``: the initial mean m0, any 1-D array-like of n numbers.
    - ``sigma0``: the initial step size σ0 > 0.
    - ``popsize``: the initial population size λ ≥ 2 (default 4 + ⌊3 ln n⌋).
    - ``rpsa``: ``False`` (λ fixed), ``True`` (RPSA with its defaults) or a dict of
      RPSA parameters: ``c_lambda``, ``r_star``, ``d_lambda``, ``lambda_min``,
      ``lambda_max``, ``sign`` ("noise_grows" or "literal"); see crates/es/README.md.
    - ``inopts``: pycma's options dict, the third positional argument as in
      ``cma.CMAEvolutionStrategy(x0, sigma0, inopts)``: pycma's ``popsize``,
      ``seed`` (``None`` or ``"time"``: drawn from OS entropy; unlike pycma, 0
      is the seed 0), ``ftarget``, ``maxfevals``, ``maxiter`` (floats such as
      ``1e5`` and ``inf`` as pycma takes them) and ``verbose`` (<= 0; R1ES prints
      nothing), and every key of ``options`` below. Names are matched ignoring
      case; any other (``bounds``, ``tolfun``, ``CMA_diagonal``...) is a
      ValueError naming it, and so is a setting given both here and as a
      keyword or in ``options``.
    - ``seed``: every random draw; the same seed gives the same numbers, bit for
      bit, as ``rpsa es --seed`` and the trainer's ES. ``None`` draws one from
      the operating system's entropy; ``es.seed`` and ``es.result.seed`` say which
      (and a pickle keeps it), so the run can be repeated.
    - ``f0``: the fitness of ``x0`` if known. It stands for the generation before
      the first (as in PyPop7 and ``rpsa es``, which evaluate x0 first) and counts
      as one evaluation; without it the first ``tell`` leaves σ (and λ) unchanged.
    - ``options``: a dict: stopping rules ``ftarget``, ``maxfevals``, ``maxiter``
      (pycma's names), ``tolsigma`` (stop when σ < it; default 1e-12), and the
      strategy's parameters ``c_cov``, ``c``, ``c_s``, ``q_star``, ``d_sigma``,
      ``weights`` ("li_zhang" or "pypop7"), ``threads`` (sampling threads; the
      samples do not depend on it). An unknown key is a ValueError naming it.

    Differences from pycma's ``CMAEvolutionStrategy``:

    - **λ changes under RPSA**: ``ask()``'s number of rows (``es.popsize``) may
      differ from one generation to the next; always size by ``len(X)``.
    - ``ask()`` takes no ``number`` other than ``popsize``, and asking twice without
      a ``tell`` returns the same population (samples are a function of seed,
      generation and index). ``tell(X, f)`` takes shape (λ, n) and fitness (λ,);
      as in pycma, the rows are used as given, so a row the caller changed (a
      repair, say) enters the update as it is, unclipped, and its fitness must be
      that of the changed row. ``ask()`` samples straight into the array it
      returns and ``tell`` reads the one it gets: no copy on either side.
    - NaN fitness is a ValueError naming its index (``inf`` is allowed).
    - ``stop()`` returns a dict of the criteria met, named ``ftarget``, ``maxfevals``,
      ``maxiter``, ``tolsigma`` and ``sigma_not_finite``; there are no pycma
      ``tolfun``/``tolx`` criteria.
    - ``result`` is a NamedTuple ``(xbest, fbest, evaluations, iterations,
      xfavorite, sigma, popsize, stop, seed)``; ``xfavorite`` is the mean. ``es.mean``,
      ``es.sigma``, ``es.popsize``, ``es.countiter``, ``es.countevals``, ``es.path``
      (the rank-one direction p) are the state.

    ``pickle`` round-trips the whole state in every state (before the first
    ``tell``, between ask and tell, after a ``tell`` of ``inf`` fitness; inf and
    NaN stay what they are): a run unpickled and continued gives the same
    numbers as one never interrupted.
    """

    def __new__(
        cls,
        x0,
        sigma0: float,
        inopts: dict | None = None,
        *,
        popsize: int | None = None,
        rpsa=None,
        seed: int | None | _Default = _SEED_DEFAULT,
        f0: float | None = None,
        options: dict | None = None,
    ):
        if inopts is not None:
            if not isinstance(inopts, dict):
                raise ValueError(
                    f"inopts = {inopts!r}: expected a dict of options, as pycma's "
                    "CMAEvolutionStrategy(x0, sigma0, inopts) takes (popsize, seed, ...); "
                    "popsize=, rpsa=, seed=, f0=, options= are keyword arguments"
                )
            kw, opts = _from_inopts(inopts)
            if "popsize" in kw:
                if popsize is not None:
                    raise ValueError("popsize is given both in inopts and as popsize=")
                popsize = kw["popsize"]
            if "seed" in kw:
                if seed is not _SEED_DEFAULT:
                    raise ValueError("seed is given both in inopts and as seed=")
                seed = kw["seed"]
            if opts:
                both = sorted(set(opts) & set(options or {}))
                if both:
                    raise ValueError(f"{', '.join(both)}: given both in inopts and in options")
                options = {**(options or {}), **opts}
        value = seed.value if isinstance(seed, _Default) else seed
        chosen: int = entropy_seed() if value is None else int(value)
        return super().__new__(
            cls, x0, sigma0, popsize=popsize, rpsa=rpsa, seed=chosen, f0=f0, options=options
        )

    @property
    def result(self) -> Result:
        t = self.result_tuple
        return Result._make((*t, dict(self.stop()), self.seed))


class ES(_core.ES):
    """Any evolution strategy of the registry, optionally with RPSA's λ control
    over it, minimising, with pycma's ask/tell::

        es = rpsa.ES("lmmaes", x0, sigma0, popsize=None, rpsa=False, seed=0)
        while not es.stop():
            X = es.ask()                      # (popsize, n) float64, a new array
            es.tell(X, [f(x) for x in X])     # smaller is better
        es.result.xbest, es.result.fbest

    ``kind`` is a registered name: ``"r1es"``, ``"sepcmaes"`` (Ros & Hansen 2008),
    ``"lmmaes"`` (Loshchilov, Glasmachers & Beyer 2019), ``"rmes"`` (Li & Zhang
    2018), ``"openai-es"`` (Salimans et al. 2017), ``"cem"`` (CEM-RL's diagonal
    CEM), or one a Rust crate registered; ``rpsa es --es KIND`` runs the same
    strategy, and the same seed and options give the same numbers, bit for bit.
    The classes ``SepCMAES``, ``LMMAES``, ``RmES``, ``OpenAIES`` and ``CEM`` are
    this class with their kind fixed (``rpsa.LMMAES(x0, sigma0, ...)``).

    Arguments, as ``R1ES``'s: ``x0`` (1-D, the initial mean), ``sigma0`` (> 0),
    ``popsize`` (λ; default the kind's), ``rpsa`` (``False``, ``True`` or a dict of
    RPSA parameters), ``seed`` (``None`` draws one from OS entropy; ``es.seed``
    says which), ``f0`` (the fitness of ``x0`` if known: one evaluation, the
    generation before the first, as ``rpsa es`` evaluates it), and ``options``: the
    stopping rules ``ftarget``, ``maxfevals``, ``maxiter``, ``tolsigma`` (default
    1e-12), ``threads`` (sampling threads; the samples do not depend on it), and
    any key of the kind's own config section (``[es.<kind>]``, as ``rpsa es --opt
    KEY=VALUE`` takes them); an unknown key is a ValueError naming it.

    Unlike ``R1ES``, ``tell(X, f)`` takes the rows ``ask()`` returned, unchanged:
    a changed row is a ValueError naming it. ``es.state()`` is the strategy's
    whole state as its checkpoint holds it; ``pickle`` round-trips everything,
    between generations and between ask and tell, and the kind-fixed classes stay
    themselves.
    """

    def __new__(
        cls,
        kind: str,
        x0,
        sigma0: float,
        *,
        popsize: int | None = None,
        rpsa=None,
        seed: int | None | _Default = _SEED_DEFAULT,
        f0: float | None = None,
        options: dict | None = None,
    ):
        value = seed.value if isinstance(seed, _Default) else seed
        chosen: int = entropy_seed() if value is None else int(value)
        return super().__new__(
            cls, kind, x0, sigma0, popsize=popsize, rpsa=rpsa, seed=chosen, f0=f0, options=options
        )

    @property
    def result(self) -> Result:
        t = self.result_tuple
        return Result._make((*t, dict(self.stop()), self.seed))


def es_kinds() -> list[str]:
    """The registered ES kinds, sorted: what ``ES(kind, ...)`` and ``rpsa es --es``
    take."""
    return list(_core.es_kinds())


def _of_kind(name: str, kind: str, paper: str) -> type[ES]:
    """``ES`` with ``kind`` fixed, as the class ``name`` of this module."""

    def __new__(cls, x0, sigma0: float, **kw):
        # ES's keywords (popsize, rpsa, seed, f0, options), the kind the class's.
        return ES.__new__(cls, kind, x0, sigma0, **kw)

    def __getnewargs__(self):
        # Unpickling calls cls.__new__(cls, x0, sigma0): the kind is the class's.
        return tuple(ES.__getnewargs__(self)[1:])

    doc = (f"{paper}: ``rpsa.ES({kind!r}, x0, sigma0, ...)`` as a class of its own "
           f"(``rpsa es --es {kind}``); see ``ES`` for the arguments.")
    return type(name, (ES,), {"__new__": __new__, "__getnewargs__": __getnewargs__,
                              "__doc__": doc, "__module__": __name__, "kind_name": kind})


SepCMAES = _of_kind("SepCMAES", "sepcmaes", "sep-CMA-ES (Ros & Hansen 2008)")
LMMAES = _of_kind("LMMAES", "lmmaes", "LM-MA-ES (Loshchilov, Glasmachers & Beyer 2019)")
RmES = _of_kind("RmES", "rmes", "Rm-ES (Li & Zhang 2018)")
OpenAIES = _of_kind("OpenAIES", "openai-es", "OpenAI-ES (Salimans et al. 2017)")
CEM = _of_kind("CEM", "cem", "CEM-RL's diagonal CEM (Pourchot & Sigaud 2019)")


def fmin(
    f: Callable[[np.ndarray], float],
    x0,
    sigma0: float,
    popsize: int | None = None,
    rpsa=False,
    seed: int | None = 0,
    options: dict | None = None,
) -> Result:
    """Minimises ``f`` with R1-ES (RPSA with ``rpsa=True`` or a dict) from ``x0``.

    As ``rpsa es`` does: f(x0) is evaluated first (``f0``), then generations run
    until ``es.stop()`` (``options``: ``ftarget``, ``maxfevals``, ``maxiter``,
    ``tolsigma``, see ``R1ES``). A generation is evaluated whole (``rpsa es`` stops
    at the first evaluation that reaches the target or the evaluation budget).
    ``seed=None`` draws the seed from OS entropy (``result.seed`` says which).
    Returns ``R1ES.result``.
    """
    x0 = np.asarray(x0, dtype=np.float64)
    es = R1ES(x0, sigma0, popsize=popsize, rpsa=rpsa, seed=seed, f0=float(f(x0)), options=options)
    while not es.stop():
        X = es.ask()
        es.tell(X, np.array([float(f(x)) for x in X]))
    return es.result


def test_function(name: str, x):
    """The test function ``name`` of ``rpsa es --fn`` (sphere, ellipsoid,
    rosenbrock, cigar, discus), computed in Rust as ``rpsa es`` does: a float for
    x of shape (n,), an array of shape (λ,) for X of shape (λ, n)."""
    return _core.test_function(name, x)
