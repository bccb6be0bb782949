"""Type stubs for crashmc._core, the compiled Rust binding (see rust/crashmc-py).

Each batch function takes input columns (contiguous float64, length 1 to broadcast or n) in
the order of the matching ``*_INPUTS`` list, and returns ``(columns, status, reason)``:
output arrays by name, a uint8 status per sample, and for a one-sample call with invalid
input the ``(argument, rule)`` it breaks. The GIL is released while the batch runs.
"""

from typing import Any, Optional

import numpy as np
import numpy.typing as npt

_F64 = npt.NDArray[np.float64]
_Result = tuple[dict[str, _F64], npt.NDArray[np.uint8], Optional[tuple[str, str]]]

class InternalError(RuntimeError):
    """A failure inside crashmc's Rust core (a bug: please report it)."""

class InputError(ValueError):
    """An argument breaks a rule of docs/model.md §10 (scalar calls) or has an unusable form.

    ``arg`` names the argument and ``rule`` states the rule it breaks.
    """

    arg: str
    rule: str
    value: object
    def __init__(self, arg: str, rule: str, value: object = None, *, show_value: bool = True) -> None: ...

# out=: the caller's buffers, one float64 array per output column and the uint8 status array
_Out = tuple[list[_F64], np.ndarray]

MOMENTUM_INPUTS: list[str]
MOMENTUM_OUTPUTS: list[str]
ENERGY_INPUTS: list[str]
ENERGY_OUTPUTS: list[str]
CRASH3_INPUTS: list[str]
CRASH3_OUTPUTS: list[str]
NONDIM_INPUTS: list[str]
NONDIM_OUTPUTS: list[str]
STATUS_NAMES: list[str]
SIN_THETA_MIN: float
AMPLIFICATION_MAX: float
SPEED_OUTPUTS: list[str]
ALPHA_WARN: float
ENERGY_RTOL: float
COS_ALPHA_MIN: float
CHUNK: int
#: standard gravity (m/s²), docs/model.md §1
G: float
#: each damaged face and the direction its normal force comes from (rad, CCW from heading)
FACE_NORMAL_ANGLES: dict[str, float]
#: samples per tile of the Monte Carlo and reconstruction engines (a sweep splits at tiles)
TILE: int
#: target ESS fraction of each tempering step
TARGET_ESS: float
#: vector instruction set of the lane kernels: "avx512", "avx2" or "baseline" (env CRASHMC_ISA)
ISA: str

def momentum(
    columns: list[_F64],
    n: int,
    ratio_mode: str,
    threads: Optional[int] = None,
    out: Optional[_Out] = None,
    outputs: Optional[list[int]] = None,
) -> _Result: ...
def energy(
    columns: list[_F64],
    n: int,
    sideswipe: bool,
    threads: Optional[int] = None,
    out: Optional[_Out] = None,
    outputs: Optional[list[int]] = None,
) -> _Result: ...
def crash3(
    columns: list[_F64],
    depths1: _F64,
    positions1: _F64,
    face1: str,
    depths2: _F64,
    positions2: _F64,
    face2: str,
    n: int,
    threads: Optional[int] = None,
    out: Optional[_Out] = None,
    outputs: Optional[list[int]] = None,
) -> _Result: ...
def nondimensional(
    columns: list[_F64], n: int, threads: Optional[int] = None, out: Optional[_Out] = None, outputs: Optional[list[int]] = None
) -> _Result: ...
def crush_energy(depths: _F64, positions: _F64, columns: list[_F64], n: int, threads: Optional[int] = None) -> _Result: ...
def crush_centroid(depths: _F64, positions: _F64, n: int, threads: Optional[int] = None) -> _Result: ...
def contact_point(
    depths: _F64, positions: _F64, face: str, columns: list[_F64], n: int, threads: Optional[int] = None
) -> _Result: ...
def stiffness_from_barrier(columns: list[_F64], n: int) -> _Result: ...
def stiffness_from_energy_line(columns: list[_F64], n: int) -> _Result: ...
def thread_count(threads: Optional[int] = None) -> int: ...
def column_cache(limit: Optional[int] = None) -> tuple[int, int]: ...

class ColumnBuffer:
    """Owner of a large fresh output column (its numpy array's base); recycled when dropped."""

class Face:
    """A damaged face of a vehicle (crash3)."""

    FRONT: Face
    RIGHT: Face
    REAR: Face
    LEFT: Face

class Contact:
    """The energy method's contact (docs/model.md §4)."""

    PINNED: Contact
    SIDESWIPE: Contact

class RatioMode:
    """What the momentum method's ``ratio`` input is (docs/model.md §3)."""

    MU_FRAC: RatioMode
    MU: RatioMode
    MU_MAX: RatioMode

class Model:
    """The model a study samples."""

    @staticmethod
    def momentum(ratio: RatioMode) -> Model: ...
    @staticmethod
    def energy(contact: Contact) -> Model: ...
    @staticmethod
    def crash3(face1: Face, face2: Face) -> Model: ...
    @property
    def input_names(self) -> list[str]: ...
    @property
    def output_names(self) -> list[str]: ...
    @property
    def profile_names(self) -> list[str]: ...

class Dist:
    """A scalar input's distribution; its parameters are checked, naming the input, when a
    study is built."""

    @staticmethod
    def const(value: float) -> Dist: ...
    @staticmethod
    def normal(mean: float, sd: float) -> Dist: ...
    @staticmethod
    def truncated_normal(mean: float, sd: float, lo: float, hi: float) -> Dist: ...
    @staticmethod
    def uniform(lo: float, hi: float) -> Dist: ...
    @staticmethod
    def triangular(lo: float, mode: float, hi: float) -> Dist: ...
    @staticmethod
    def lognormal(mu: float, sigma: float) -> Dist: ...
    @staticmethod
    def empirical(data: list[float]) -> Dist: ...

class Pair:
    """Two inputs sampled jointly on a Gaussian copula, as themselves or through a §7
    stiffness line."""

    @staticmethod
    def correlated(a: str, b: str, first: Dist, second: Dist, *, rho: float) -> Pair: ...
    @staticmethod
    def barrier_line(a: str, b: str, b0: Dist, b1: Dist, *, rho: float, mass: float, width: float) -> Pair: ...
    @staticmethod
    def energy_line(a: str, b: str, d0: Dist, d1: Dist, *, rho: float) -> Pair: ...

class ProfileSpec:
    """A sampled crush profile: point j = mean[j] + sd[j] z_j + offset_sd z_0 (clipped at 0
    with ``clip_zero``)."""

    def __init__(self, mean: list[float], sd: list[float], offset_sd: float = 0.0, clip_zero: bool = False) -> None: ...

class McAccumulator:
    """Mergeable, exact statistics of a study's blocks."""

    @property
    def n(self) -> int: ...
    @property
    def status_counts(self) -> list[int]: ...
    def merge(self, other: McAccumulator) -> None: ...
    def to_bytes(self) -> bytes: ...
    @staticmethod
    def from_bytes(data: bytes) -> McAccumulator: ...
    def count(self, k: int) -> int: ...
    def mean(self, k: int) -> float: ...
    def std(self, k: int) -> float: ...
    def min(self, k: int) -> float: ...
    def max(self, k: int) -> float: ...
    def quantile(self, k: int, q: float) -> float: ...
    def histogram(self, k: int) -> tuple[npt.NDArray[np.uint64], float, float, int, int]: ...

class McStudy:
    """A validated Monte Carlo study (built by crashmc.mc.plan.Plan.study). A refused study
    raises crashmc.InputError naming the input or option."""

    def __init__(
        self,
        model: Model,
        inputs: dict[str, Dist],
        pairs: list[Pair],
        profiles: list[ProfileSpec],
        *,
        outputs: list[str],
        accept: list[int],
        accept_speeds: list[int],
        seed: int,
        n: int,
        block_size: int,
        bins: int,
    ) -> None: ...
    @property
    def n_blocks(self) -> int: ...
    @property
    def input_names(self) -> list[str]: ...
    @property
    def output_names(self) -> list[str]: ...
    @property
    def dimensions(self) -> list[tuple[str, str]]: ...
    def run(self, start: int, end: int, threads: Optional[int] = None) -> McAccumulator: ...
    def empty(self) -> McAccumulator: ...
    def run_uniforms(self, u: npt.NDArray[np.float64], threads: Optional[int] = None) -> McAccumulator: ...
    def solve_uniforms(
        self, u: npt.NDArray[np.float64], threads: Optional[int] = None
    ) -> tuple[list[_F64], npt.NDArray[np.uint8]]: ...
    def samples(self, k: int) -> tuple[list[_F64], list[npt.NDArray[np.float64]], list[_F64], npt.NDArray[np.uint8]]: ...

class Column:
    """A value of a sample that evidence refers to: model input, model output or evidence input
    ``k`` (positions in the model's and the problem's name lists)."""

    @staticmethod
    def input(k: int) -> Column: ...
    @staticmethod
    def output(k: int) -> Column: ...
    @staticmethod
    def aux(k: int) -> Column: ...

class Evidence:
    """One evidence item (docs/model.md §13); the problem checks its indices."""

    @staticmethod
    def observe(column: Column, value: float, sd: float) -> Evidence: ...
    @staticmethod
    def bounds(column: Column, lo: float, hi: float) -> Evidence: ...
    @staticmethod
    def runout(
        vx: int, vy: int, distance: int, drag: int, *, direction: float, direction_sd: float, speed_sd: float
    ) -> Evidence: ...
    @staticmethod
    def crush_energy(
        energy_loss: int,
        pdof: int,
        theta: int,
        *,
        faces: tuple[Face, Face],
        a: list[int],
        b: list[int],
        profiles: list[int],
        rel_sd: float,
    ) -> Evidence: ...

class RecordLayout:
    """Where each value of a particle record lives: inputs, outputs, evidence inputs, log L,
    the status, then per item log L_k, CHECKS check values and DERIVED derived values."""

    CHECKS: int
    DERIVED: int
    def __init__(self, n_inputs: int, n_outputs: int, n_aux: int, n_items: int) -> None: ...
    @property
    def width(self) -> int: ...
    @property
    def log_likelihood(self) -> int: ...
    @property
    def status(self) -> int: ...
    def input(self, k: int) -> int: ...
    def output(self, k: int) -> int: ...
    def aux(self, k: int) -> int: ...
    def item_log_likelihood(self, k: int) -> int: ...
    def item_check(self, k: int, j: int) -> int: ...
    def item_derived(self, k: int, j: int) -> int: ...

class InferProblem:
    """A validated reconstruction problem (study, evidence inputs, items): what an TemperedRun is
    built on, and what a worker of a distributed sweep moves particles with. Errors are
    crashmc.InputError."""

    def __init__(
        self,
        model: Model,
        inputs: dict[str, Dist],
        pairs: list[Pair],
        profiles: list[ProfileSpec],
        aux_names: list[str],
        aux_inputs: dict[str, Dist],
        aux_pairs: list[Pair],
        aux_profile_names: list[str],
        aux_profiles: list[ProfileSpec],
        items: list[Evidence],
        accept: list[int],
    ) -> None: ...
    @property
    def dim(self) -> int: ...
    @property
    def record_len(self) -> int: ...
    @property
    def layout(self) -> RecordLayout: ...
    def sweep(
        self,
        sweep: Sweep,
        first_tile: int,
        z: npt.NDArray[np.float64],
        rec: npt.NDArray[np.float64],
        threads: Optional[int] = None,
    ) -> int: ...
    @property
    def outputs_read(self) -> list[int]: ...

class Sweep:
    """One Metropolis sweep's parameters (picklable)."""

    def __init__(self, key: int, beta: float, scale: float, chol: list[float]) -> None: ...
    @property
    def key(self) -> int: ...
    @property
    def beta(self) -> float: ...
    @property
    def scale(self) -> float: ...
    @property
    def chol(self) -> list[float]: ...

class TemperedRun:
    """A tempered particle system for one reconstruction (``crashmc.infer``, §13), driven a
    call at a time. Errors are crashmc.InputError."""

    def __init__(
        self,
        problem: InferProblem,
        *,
        particles: int,
        islands: int,
        seed: int,
        threads: Optional[int] = None,
    ) -> None: ...
    @property
    def beta(self) -> float: ...
    @property
    def evals(self) -> int: ...
    @property
    def particles(self) -> int: ...
    @property
    def islands(self) -> int: ...
    @property
    def dim(self) -> int: ...
    @property
    def record_len(self) -> int: ...
    @property
    def scale(self) -> float: ...
    @property
    def stages(self) -> int: ...
    @property
    def log_z(self) -> list[float]: ...
    def ess_fraction_at(self, beta: float) -> float: ...
    def next_beta(self, target: float) -> float: ...
    def reweight(self, beta: float) -> None: ...
    def resample(self) -> None: ...
    def moves(self, k: int, threads: Optional[int] = None) -> float: ...
    def weights(self) -> _F64: ...
    def island_log_weights(self) -> _F64: ...
    def records(self) -> npt.NDArray[np.float64]: ...
    def state_bytes(self) -> bytes: ...
    def restore(self, state: bytes) -> None: ...
    def begin_stage(self, n: int) -> int: ...
    def end_stage(self, rates: list[float]) -> None: ...
    @property
    def schedule(self) -> dict[str, Any]: ...
    def begin_sweep(self) -> Sweep: ...
    def end_sweep(self, accepted: int) -> float: ...
    def latent_rows(self, start: int, end: int) -> npt.NDArray[np.float64]: ...
    def record_rows(self, start: int, end: int) -> npt.NDArray[np.float64]: ...
    def set_rows(self, start: int, z: npt.NDArray[np.float64], rec: npt.NDArray[np.float64]) -> None: ...

class WeightedAccumulator:
    """Mergeable, exact statistics of a weighted run's blocks (quantized weights, weighted
    histograms, exact weighted sums)."""

    @property
    def n(self) -> int: ...
    @property
    def status_counts(self) -> list[int]: ...
    @property
    def weight_sum(self) -> float: ...
    @property
    def weight_sum_sq(self) -> float: ...
    @property
    def largest_fraction(self) -> float: ...
    @property
    def positive(self) -> int: ...
    @property
    def saturated(self) -> int: ...
    @property
    def ess(self) -> float: ...
    def merge(self, other: WeightedAccumulator) -> None: ...
    def to_bytes(self) -> bytes: ...
    @staticmethod
    def from_bytes(data: bytes) -> WeightedAccumulator: ...
    def weight(self, k: int) -> float: ...
    def mean(self, k: int) -> float: ...
    def std(self, k: int) -> float: ...
    def min(self, k: int) -> float: ...
    def max(self, k: int) -> float: ...
    def quantile(self, k: int, q: float) -> float: ...
    def cdf(self, k: int, x: float) -> float: ...
    def histogram(self, k: int) -> tuple[_F64, float, float]: ...

class WeightedRun:
    """The weighted engine on one problem: the forward engine's proposals weighted in place by
    the evidence (``crashmc.infer`` with weak evidence). Errors are crashmc.InputError."""

    def __init__(
        self,
        problem: InferProblem,
        columns: list[int],
        *,
        seed: int,
        n: int,
        block_size: int,
        bins: int,
        keep: int,
        threads: Optional[int] = None,
    ) -> None: ...
    @property
    def n_blocks(self) -> int: ...
    @property
    def n(self) -> int: ...
    @property
    def columns(self) -> list[int]: ...
    @property
    def ll_ref(self) -> float: ...
    def run(self, start: int, end: int, threads: Optional[int] = None) -> WeightedAccumulator: ...
    def empty(self) -> WeightedAccumulator: ...
    def kept(self) -> npt.NDArray[np.float64]: ...
