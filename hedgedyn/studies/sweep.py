"""Sweeps: many closed-loop runs (controller x perturbation family x sample) into one table.

A sweep is a list of :class:`RunSpec` (:func:`plan_sweep`): for each perturbation family of
:data:`~hedgedyn.studies.perturbations.FAMILIES`, ``samples`` scenarios drawn by Latin hypercube
sampling
(:func:`hedgedyn.studies.perturbations.sample_family`), each run with every controller -- the
controllers see the *same* scenarios, so their results can be compared sample by sample.
:func:`run_sweep` runs the specs and returns a tidy :class:`pyarrow.Table`, one row per run
(:data:`COLUMNS`): the inputs, the metrics of :mod:`~hedgedyn.simulation.metrics` per joint,
``success``
and ``error``.

Reliability
    A run that raises is recorded with ``success = False`` and the exception's type and message
    in ``error`` (metrics null); the sweep goes on. Each finished run is written at once to its
    own file ``<run_id>.json`` in the journal directory (``<out>.parts/`` by default), atomically
    (temporary file, then :func:`os.replace`); the run id is a hash of the run's inputs. A
    sweep that is interrupted (Ctrl-C, a killed job, a lost cluster) and started again with the
    same arguments skips every run already in the journal and runs only the missing ones; the
    table is then written from the journal in plan order, again atomically. No run is redone,
    none is lost or duplicated. Ctrl-C raises :class:`SweepInterrupted`, which says how many
    runs the journal kept; the ``process`` backend's workers die with the sweep's process,
    even when it is killed with SIGKILL.
Backends
    ``"inprocess"`` (one run after another), ``"process"`` (a local
    :class:`~concurrent.futures.ProcessPoolExecutor`, ``spawn`` start method; the default) and
    ``"dask"`` (:mod:`dask.distributed`: the scheduler at ``scheduler``, or a
    :class:`~dask.distributed.LocalCluster` made for the sweep). The pool and the cluster get
    the runs in batches (:func:`hedgedyn.studies.batch.iter_batches`: one task carries several
    runs, each worker keeps its arm, gains and controllers for all of them), and each
    finished batch's runs are journalled as it comes back. Every run is a pure function
    of its spec -- the controllers keep the gains tuned on the nominal arm, the noise is
    seeded -- so the table does not depend on the backend or the number of workers. Only the
    client writes files, so Dask workers on other machines need no shared file system.
Output
    ``.parquet`` (pyarrow) or ``.csv`` by the file's extension (:func:`write_table`,
    :func:`read_table`).

Each worker process caches the nominal arm, the tuned base gains per case and the controllers
(:func:`run_one`); a perturbed arm is built per run (its loops compiled per plant until the
plant's parameters are inputs of the compiled loops:
:attr:`hedgedyn.plant.HydraulicArm.parametric`).
"""

from __future__ import annotations

import hashlib
import json
import warnings
from collections.abc import Callable, Iterable, Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Final

import numpy as np

from hedgedyn import paper
from hedgedyn._checks import positive_int
from hedgedyn._io import (
    atomic_write,
    check_output_dir,
    check_output_path,
    make_output_dir,
    write_text,
)
from hedgedyn._native import check_interrupt, interrupts_as_themselves
from hedgedyn.errors import (
    DataNotFoundError,
    InputError,
    InputTypeError,
    SweepError,
)
from hedgedyn.paper.data import CONTROLLERS
from hedgedyn.params import HydraulicParams, load_params
from hedgedyn.plant import HydraulicArm
from hedgedyn.simulation import ENGINES, simulate
from hedgedyn.simulation.grid import sample_count
from hedgedyn.studies.batch import BACKENDS, BatchError, RowError, iter_batches
from hedgedyn.studies.perturbations import (
    FAMILIES,
    Scenario,
    build_run,
    perturbed_arm,
    sample_family,
)

__all__ = [
    "BACKENDS",
    "COLUMNS",
    "DEFAULT_SWEEP_ENGINE",
    "PlantSpec",
    "RunSpec",
    "SweepError",
    "SweepInterrupted",
    "available_controllers",
    "check_plan",
    "journal_dir",
    "plan_sweep",
    "read_journal",
    "read_table",
    "run_one",
    "run_sweep",
    "write_table",
]

#: Version of the run-id recipe and the row layout; bump when either changes.
#: Engine of sweep runs unless told otherwise (it has the sensor models the families use).
DEFAULT_SWEEP_ENGINE: Final[str] = "rk4"
_FORMAT: Final[int] = 2  # 2: the engine is an input
_N_JOINTS: Final[int] = 4
_METRICS: Final[tuple[str, ...]] = ("mae", "rmse", "max_error", "overshoot", "tracking_time")


def _scenario_columns() -> list[tuple[str, str]]:
    types = {"case": "string", "disturbance": "string", "seed": "int64"}
    out = []
    for key in Scenario().to_dict():
        out.append((key, types.get(key, "float64")))
    return out


#: Columns of the sweep table, in order, with their Arrow types. Metrics (rad; tracking time
#: in s, ``inf`` if never within the band) are null for a failed run.
COLUMNS: Final[tuple[tuple[str, str], ...]] = (
    ("run_id", "string"),
    ("controller", "string"),
    ("family", "string"),
    ("sample", "int64"),
    ("t_final", "float64"),
    ("dt", "float64"),
    ("engine", "string"),
    *_scenario_columns(),
    ("params", "string"),
    ("cylinder_model", "string"),
    ("valve_model", "string"),
    ("success", "bool"),
    ("error", "string"),
    ("t_end", "float64"),
    ("idas_steps", "int64"),
    *((f"{m}_{j + 1}", "float64") for m in _METRICS for j in range(_N_JOINTS)),
)


#: The plant columns of a table written before they existed: the shipped plant.
_DEFAULT_PLANT_COLUMNS: Final[dict[str, str]] = {
    "params": "",
    "cylinder_model": "load-pressure",
    "valve_model": "linear",
}


@dataclass(frozen=True, slots=True)
class PlantSpec:
    """The nominal plant of a sweep: a parameter file and the actuator models.

    Build it with :meth:`from_file`, which reads and validates the file at once (a sweep's
    workers then read the same bytes: the file's SHA-256 is part of the spec and checked).
    The default is the shipped plant (:meth:`hedgedyn.plant.HydraulicArm.default`).
    """

    params: str = ""
    """Path of the TOML parameter file (:func:`hedgedyn.params.load_params`); ``""``: the
    shipped defaults."""
    params_sha256: str = ""
    """SHA-256 of the file's bytes (``""`` for the shipped defaults)."""
    cylinder_model: str = "load-pressure"
    """``"load-pressure"`` or ``"two-chamber"``."""
    valve_model: str = "linear"
    """``"linear"`` or ``"orifice"`` (the two-chamber model needs ``"orifice"``)."""
    outside_range: str = "error"
    """A value of the file outside its declared range: ``"error"`` (refused) or ``"warn"``
    (accepted with a warning), as in :func:`~hedgedyn.params.load_params`."""

    @classmethod
    def from_file(
        cls,
        params: str | Path | None = None,
        *,
        cylinder_model: str = "load-pressure",
        valve_model: str | None = None,
        outside_range: str = "error",
    ) -> PlantSpec:
        """The spec of the plant of ``params`` (a TOML file; the shipped set if None).

        Raises
        ------
        hedgedyn.errors.DataNotFoundError
            If the file does not exist.
        hedgedyn.errors.InputError
            If it is not a valid parameter file (the same checks as
            :func:`~hedgedyn.params.load_params`, ranges included) or the models are unknown
            or do not go together.
        """
        if cylinder_model not in ("load-pressure", "two-chamber"):
            raise InputError(
                f"cylinder_model must be 'load-pressure' or 'two-chamber', got {cylinder_model!r}"
            )
        if valve_model is None:
            valve_model = "orifice" if cylinder_model == "two-chamber" else "linear"
        if valve_model not in ("linear", "orifice"):
            raise InputError(f"valve_model must be 'linear' or 'orifice', got {valve_model!r}")
        if cylinder_model == "two-chamber" and valve_model != "orifice":
            raise InputError(
                "cylinder_model 'two-chamber' needs valve_model 'orifice' (the four metering "
                f"edges), got {valve_model!r}"
            )
        path, digest = "", ""
        if params is not None:
            # every check of the file, now (one line naming it)
            load_params(params, outside_range=outside_range)  # type: ignore[arg-type]
            path = str(params)
            digest = hashlib.sha256(Path(params).read_bytes()).hexdigest()
        return cls(path, digest, cylinder_model, valve_model, outside_range)

    def columns(self) -> dict[str, str]:
        """The plant's columns of the sweep table."""
        label = f"{self.params} (sha256 {self.params_sha256[:16]})" if self.params else ""
        return {
            "params": label,
            "cylinder_model": self.cylinder_model,
            "valve_model": self.valve_model,
        }

    def hydraulic_params(self) -> HydraulicParams:
        """The parameter set; the file is read again and must hold the same bytes.

        Raises
        ------
        hedgedyn.errors.InputError
            If the file changed since the spec was made.
        """
        if not self.params:
            return load_params()
        raw = Path(self.params).read_bytes()
        if hashlib.sha256(raw).hexdigest() != self.params_sha256:
            raise InputError(
                f"parameter file {self.params!r} changed since the sweep was planned (its "
                "SHA-256 differs); plan the sweep again"
            )
        return load_params(self.params, outside_range=self.outside_range)  # type: ignore[arg-type]

    def nominal_arm(self) -> HydraulicArm:
        """The nominal arm of this plant (:meth:`hedgedyn.plant.HydraulicArm.default`)."""
        return HydraulicArm.default(
            params=None if not self.params else self.hydraulic_params(),
            cylinder_model=self.cylinder_model,  # type: ignore[arg-type]
            valve_model=self.valve_model,  # type: ignore[arg-type]
        )


class SweepInterrupted(KeyboardInterrupt):
    """A sweep stopped by Ctrl-C: how many of its runs the journal keeps, and how to resume.

    A :class:`KeyboardInterrupt` (so code that catches that still stops), raised by
    :func:`run_sweep` in place of the bare interrupt.
    """

    def __init__(self, kept: int, total: int, journal: Path | None) -> None:
        self.kept = int(kept)
        """Runs in the journal (finished before the interruption, in this or earlier calls)."""
        self.total = int(total)
        """Runs of the sweep."""
        self.journal = journal
        """The journal directory, or None if the sweep had none (nothing kept)."""
        super().__init__(self.message)

    @property
    def message(self) -> str:
        """One line: what was kept and how to resume."""
        if self.journal is None:
            return (
                f"sweep interrupted: {self.total} runs planned, none kept (no results file "
                "or journal was given, so there is nothing to resume from)"
            )
        runs = "run" if self.total == 1 else "runs"
        return (
            f"sweep interrupted: {self.kept} of {self.total} {runs} kept in "
            f"{str(self.journal)!r}; run the same sweep again to resume (the kept runs are "
            "not redone)"
        )


# ---------------------------------------------------------------------------- plan
@dataclass(frozen=True, slots=True)
class RunSpec:
    """One run of a sweep: a controller on a scenario."""

    controller: str
    """Controller name (:data:`hedgedyn.paper.CONTROLLERS`)."""
    family: str
    """Perturbation family the scenario was drawn from."""
    sample: int
    """Index of the scenario within its family."""
    scenario: Scenario
    """The run's conditions."""
    t_final: float = 10.0
    """Simulated time (s)."""
    dt: float = 1e-3
    """Sampling period (s)."""
    engine: str = DEFAULT_SWEEP_ENGINE
    """Engine of :func:`hedgedyn.simulate` (``"rk4"``: the compiled loop, which has the sensor
    models the families need)."""
    plant: PlantSpec = PlantSpec()
    """The nominal plant (the shipped one by default): its parameter file and models."""

    def inputs(self) -> dict[str, Any]:
        """The run's inputs as a flat dict (the table's input columns)."""
        return {
            "controller": self.controller,
            "family": self.family,
            "sample": int(self.sample),
            "t_final": float(self.t_final),
            "dt": float(self.dt),
            "engine": str(self.engine),
            **self.scenario.to_dict(),
            **self.plant.columns(),
        }

    @property
    def run_id(self) -> str:
        """Deterministic id: SHA-256 of the canonical JSON of the inputs, 20 hex digits (the
        plant's columns count only for another plant than the shipped one, so the ids of
        the shipped plant's runs are those of earlier versions)."""
        inputs = self.inputs()
        if self.plant == PlantSpec():
            for key in _DEFAULT_PLANT_COLUMNS:
                del inputs[key]
        else:  # the file's content, not its path, identifies the plant
            inputs["params"] = self.plant.params_sha256
        text = json.dumps({"format": _FORMAT, **inputs}, sort_keys=True)
        return hashlib.sha256(text.encode()).hexdigest()[:20]


def available_controllers(
    names: Iterable[str], cases: Iterable[str] = ("top",), plant: PlantSpec | None = None
) -> tuple[list[str], dict[str, str]]:
    """Split controller names into those that can be built and those pending, with reasons.

    Each controller is built once per case on the nominal arm (as :func:`run_one` does); one
    whose construction raises :class:`NotImplementedError`, :class:`ImportError` or
    :class:`FileNotFoundError` (e.g. ``"ANFIS-PID"`` before its networks are trained)
    is pending, so that a sweep does not fill its table with runs that cannot start.
    The built controllers stay in this process's cache.

    Raises
    ------
    ValueError
        For a name that is not a controller of :data:`hedgedyn.paper.CONTROLLERS`.
    """
    ok: list[str] = []
    pending: dict[str, str] = {}
    for name in names:
        if name not in CONTROLLERS:
            raise InputError(f"unknown controller {name!r}; expected one of {CONTROLLERS}")
        try:
            for case in cases:
                _controller(name, case, plant or PlantSpec())
        except (NotImplementedError, ImportError, FileNotFoundError) as exc:
            pending[name] = f"{type(exc).__name__}: {exc}"
            continue
        ok.append(name)
    return ok, pending


def plan_sweep(
    controllers: Sequence[str],
    families: Sequence[str] | None = None,
    samples: int = 8,
    *,
    seed: int = 0,
    case: str = "top",
    t_final: float = 10.0,
    dt: float = 1e-3,
    engine: str = "rk4",
    plant: PlantSpec | None = None,
) -> list[RunSpec]:
    """The runs of a sweep, in a fixed order (family, sample, controller).

    Parameters
    ----------
    controllers : sequence of str
        E.g. ``["PID", "FPID"]``.
    families : sequence of str, optional
        Keys of :data:`~hedgedyn.studies.perturbations.FAMILIES`; all of them by default.
    samples : int
        Scenarios per family (families without ranges have one).
    seed : int
        Seed of the sampling.
    case : {"top", "side"}
        Case of the families that do not fix one.
    t_final, dt : float
        Run length and sampling period (s).
    engine : {"rk4", "sampled", "continuous"}
        Engine of every run (:data:`hedgedyn.simulation.ENGINES`); ``"continuous"`` has no
        sensor models, so the families with sensor noise fail on it.
    plant : PlantSpec, optional
        The nominal plant (:meth:`PlantSpec.from_file`); the shipped one by default.

    Raises
    ------
    hedgedyn.errors.InputError
        On an unknown family, controller or engine, duplicate names, or no controller.
    """
    plant = PlantSpec() if plant is None else plant
    if not isinstance(plant, PlantSpec):
        raise InputTypeError(f"plant must be a PlantSpec, got {type(plant).__name__}")
    ctrls, fams = check_plan(
        controllers, families, samples, seed=seed, t_final=t_final, dt=dt, engine=engine
    )
    t_final = float(t_final)
    specs = []
    for fam in fams:
        for i, sc in enumerate(sample_family(fam, samples, seed=seed, t_final=t_final, case=case)):
            specs.extend(
                RunSpec(c, fam, i, sc, t_final=t_final, dt=float(dt), engine=engine, plant=plant)
                for c in ctrls
            )
    return specs


def check_plan(
    controllers: Sequence[str],
    families: Sequence[str] | None = None,
    samples: int = 8,
    *,
    seed: int = 0,
    t_final: float = 10.0,
    dt: float = 1e-3,
    engine: str = "rk4",
) -> tuple[list[str], list[str]]:
    """Check the options of :func:`plan_sweep` without drawing any scenario (milliseconds);
    return the controllers and families as lists.

    Raises
    ------
    hedgedyn.errors.InputError
        On an unknown family, controller or engine, duplicate names, no controller, a run
        length that is not a whole number of samples, a ``samples`` that is not a positive
        integer or a ``seed`` that is not a non-negative integer.
    """
    if engine not in ENGINES:
        raise InputError(f"engine must be one of {ENGINES}, got {engine!r}")
    ctrls = list(controllers)
    if not ctrls:
        raise InputError("at least one controller is needed")
    for c in ctrls:
        if c not in CONTROLLERS:
            raise InputError(f"unknown controller {c!r}; expected one of {CONTROLLERS}")
    fams = list(FAMILIES) if families is None else list(families)
    if not fams:
        raise InputError("at least one perturbation family is needed")
    for name, items in (("controller", ctrls), ("family", fams)):
        if len(set(items)) != len(items):
            raise InputError(f"duplicate {name} names in {items}")
    sample_count(t_final, dt)  # the same run-length checks as every engine
    if isinstance(samples, bool) or not isinstance(samples, (int, np.integer)) or samples < 1:
        raise InputError(
            f"samples must be a positive integer (scenarios per family), got {samples!r}"
        )
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)) or seed < 0:
        raise InputError(f"seed must be a non-negative integer, got {seed!r}")
    for fam in fams:
        if fam not in FAMILIES:
            raise InputError(
                f"unknown perturbation family {fam!r}; expected one of {list(FAMILIES)}"
            )
    return ctrls, fams


# ---------------------------------------------------------------------------- one run
_CACHE: dict[Any, Any] = {}


def _nominal_arm(plant: PlantSpec) -> Any:
    key = ("arm", plant)
    if key not in _CACHE:
        _CACHE[key] = HydraulicArm.default() if plant == PlantSpec() else plant.nominal_arm()
    return _CACHE[key]


def _controller(name: str, case: str, plant: PlantSpec) -> Any:
    key = ("ctrl", name, case, plant)
    if key not in _CACHE:
        tkey = ("tuned", case, plant)
        if tkey not in _CACHE:
            _CACHE[tkey] = paper.base_gains(case, _nominal_arm(plant))
        _CACHE[key] = paper.controller(name, _nominal_arm(plant), case=case, tuned=_CACHE[tkey])
    return _CACHE[key]


def _empty_metrics() -> dict[str, Any]:
    return {f"{m}_{j + 1}": None for m in _METRICS for j in range(_N_JOINTS)}


@interrupts_as_themselves
def run_one(spec: RunSpec) -> dict[str, Any]:
    """Run one spec and return its table row; an ``Exception`` becomes a failed row.

    The controller is built on the nominal arm with the base gains tuned there
    (:func:`hedgedyn.paper.controller`); the plant is the scenario's
    (:func:`hedgedyn.studies.perturbations.build_run`). ``BaseException`` (``KeyboardInterrupt``,
    ``SystemExit``) is not caught.
    """
    row: dict[str, Any] = {"run_id": spec.run_id, **spec.inputs()}
    try:
        sc = spec.scenario
        nominal = _nominal_arm(spec.plant)
        if sc.nominal_plant:
            plant = nominal
        else:
            plant = perturbed_arm(
                sc,
                params=spec.plant.hydraulic_params(),
                cylinder_model=spec.plant.cylinder_model,
                valve_model=spec.plant.valve_model,
            )
        inputs = build_run(sc, t_final=spec.t_final, dt=spec.dt, plant=plant, nominal=nominal)
        ctrl = _controller(spec.controller, sc.case, spec.plant)
        res = simulate(
            inputs.plant,
            ctrl,
            inputs.reference,
            t_final=spec.t_final,
            dt=spec.dt,
            x0=inputs.x0,
            disturbance=inputs.disturbance,
            measurement=inputs.measurement,
            raise_on_failure=False,
            engine=spec.engine,
        )
        # a run that failed before its first output keeps no sample: the time it failed at
        row["t_end"] = float(res.t[-1]) if res.t.size else float(res.stats.get("t_reached", 0))
        steps = res.stats.get("nsteps")
        row["idas_steps"] = None if steps is None else int(steps)
        if res.success:
            m = res.metrics()
            for name in _METRICS:
                for j, v in enumerate(getattr(m, name)):
                    row[f"{name}_{j + 1}"] = float(v)
            row.update(success=True, error="")
        else:
            row.update(_empty_metrics(), success=False, error=f"SimulationError: {res.message}")
    except Exception as exc:  # a failed run is a result, not the end of the sweep
        check_interrupt()  # a Ctrl-C that native code made an exception of
        row.setdefault("t_end", None)
        row.setdefault("idas_steps", None)
        row.update(_empty_metrics(), success=False, error=f"{type(exc).__name__}: {exc}")
    return row


# ---------------------------------------------------------------------------- files
def _schema() -> Any:
    import pyarrow as pa

    return pa.schema([(name, pa.type_for_alias(kind)) for name, kind in COLUMNS])


def _to_table(rows: Sequence[Mapping[str, Any]]) -> Any:
    import pyarrow as pa

    schema = _schema()
    cols = {name: [r.get(name) for r in rows] for name in schema.names}
    return pa.Table.from_pydict(cols, schema=schema)


def _format(path: Path) -> str:
    suffix = path.suffix.lower()
    if suffix == ".parquet":
        return "parquet"
    if suffix == ".csv":
        return "csv"
    raise InputError(f"results file {str(path)!r} must end in .parquet or .csv")


def write_table(table: Any, path: str | Path) -> Path:
    """Write a sweep table atomically as Parquet or CSV, chosen by the file's extension.

    Raises
    ------
    ValueError
        If the extension is neither ``.parquet`` nor ``.csv``.
    """
    if not hasattr(table, "num_rows"):
        raise InputTypeError(f"table must be a pyarrow.Table, got {type(table).__name__}")
    target = Path(path)
    kind = _format(target)
    if kind == "parquet":
        import pyarrow.parquet as pq

        return atomic_write(target, lambda tmp: pq.write_table(table, tmp))
    import pyarrow.csv as pcsv

    return atomic_write(target, lambda tmp: pcsv.write_csv(table, tmp))


def read_table(path: str | Path) -> Any:
    """Read a sweep table written by :func:`write_table` (Parquet or CSV) as a pyarrow Table.

    Raises
    ------
    hedgedyn.errors.DataNotFoundError
        If the file does not exist.
    hedgedyn.errors.InputError
        On an unknown extension, a file that cannot be read as Parquet or CSV (corrupt,
        truncated, another format) or one without the sweep's columns; the message names
        the file.
    """
    import pyarrow as pa

    src = Path(path)
    kind = _format(src)
    if src.is_dir():
        raise InputError(f"results file {str(src)!r} is a directory, not a sweep table")
    if not src.is_file():
        raise DataNotFoundError(f"results file {str(src)!r} does not exist")
    try:
        if kind == "parquet":
            import pyarrow.parquet as pq

            table = pq.read_table(src)
        else:
            import pyarrow.csv as pcsv

            schema = _schema()
            opts = pcsv.ConvertOptions(
                column_types=schema, strings_can_be_null=False, quoted_strings_can_be_null=False
            )
            table = pcsv.read_csv(src, convert_options=opts)
    except (pa.ArrowException, OSError, ValueError) as exc:
        what = "CSV" if kind == "csv" else "Parquet"
        raise InputError(
            f"results file {str(src)!r} cannot be read as {what} (corrupt, truncated or "
            f"another format?): {_reason(exc)}"
        ) from None
    for name, value in _DEFAULT_PLANT_COLUMNS.items():  # a table from before these columns
        if name not in table.column_names:
            import pyarrow as pa

            table = table.append_column(name, pa.array([value] * table.num_rows, pa.string()))
    missing = [n for n, _ in COLUMNS if n not in table.column_names]
    if missing:
        shown = ", ".join(missing[:4]) + (", ..." if len(missing) > 4 else "")
        raise InputError(
            f"results file {str(src)!r} is not a sweep table: it lacks {len(missing)} of the "
            f"{len(COLUMNS)} sweep columns ({shown})"
        )
    try:
        return table.select([n for n, _ in COLUMNS]).cast(_schema())
    except (pa.ArrowException, ValueError) as exc:
        raise InputError(
            f"results file {str(src)!r} has a sweep column of the wrong type: {_reason(exc)}"
        ) from None


def _reason(exc: BaseException) -> str:
    """The first line of a reader's message, printable and short (a CSV parser quotes the
    file's bytes, which may be binary)."""
    text = (str(exc).splitlines() or [type(exc).__name__])[0]
    text = "".join(c if c.isprintable() and ord(c) < 0x7F else "?" for c in text)
    return text if len(text) <= 160 else text[:157] + "..."


def journal_dir(out: str | Path) -> Path:
    """Default journal directory of a results file: ``<out>.parts`` beside it."""
    p = Path(out)
    return p.with_name(p.name + ".parts")


def _write_part(journal: Path, row: Mapping[str, Any]) -> None:
    # allow_nan: a part must give back the row exactly (a tracking time never reached is
    # inf); parts are the sweep's own files, read only by read_journal.
    text = json.dumps(row, sort_keys=True, allow_nan=True)
    write_text(journal / f"{row['run_id']}.json", text + "\n")


def read_journal(journal: str | Path) -> dict[str, dict[str, Any]]:
    """The rows of a journal directory by run id (missing directory: empty).

    Temporary files of interrupted writes are ignored; a part that cannot be parsed is
    reported by a warning and treated as missing (its run is done again).
    """
    d = Path(journal)
    rows: dict[str, dict[str, Any]] = {}
    if not d.is_dir():
        return rows
    for f in sorted(d.glob("*.json")):
        try:
            row = json.loads(f.read_text())
            if not isinstance(row, dict) or row.get("run_id") != f.stem:
                raise InputError("run_id does not match the file name")
        except (OSError, ValueError) as exc:
            warnings.warn(f"ignoring unreadable journal part {f}: {exc}", stacklevel=2)
            continue
        rows[f.stem] = row
    return rows


# ---------------------------------------------------------------------------- backends
def _progress(total: int, initial: int, enabled: bool) -> Any:
    from tqdm import tqdm

    return tqdm(total=total, initial=initial, disable=not enabled, desc="sweep", unit="run")


def _run_inprocess(todo: Sequence[RunSpec], runner: Callable, done: Callable) -> None:
    for spec in todo:
        try:
            row = runner(spec)
        except Exception as exc:  # as the other backends: recorded, not fatal
            check_interrupt()  # a Ctrl-C that native code made an exception of
            row = _failed_row(spec, exc)
        done(spec, row)


def _run_batched(
    todo: Sequence[RunSpec],
    runner: Callable,
    done: Callable,
    backend: str,
    workers: int | None,
    scheduler: str | None,
    batch_size: int | None,
) -> None:
    """The ``process`` and ``dask`` backends: batches of specs (:mod:`hedgedyn.studies.batch`);
    each finished run is handed to ``done`` (journalled) as its batch comes back."""
    try:
        for i, row in iter_batches(
            runner,
            todo,
            backend=backend,
            workers=workers,
            batch_size=batch_size,
            scheduler=scheduler,
            errors="return",
        ):
            spec = todo[i]
            if isinstance(row, RowError):  # raised by the runner outside run_one's guard
                row = {**_failed_row(spec, RuntimeError()), "error": str(row)}
            done(spec, row)
    except BatchError as exc:
        raise SweepError(
            f"{exc}; the finished runs are in the journal: run the sweep again to resume"
        ) from exc


def _failed_row(spec: RunSpec, exc: BaseException) -> dict[str, Any]:
    return {
        "run_id": spec.run_id,
        **spec.inputs(),
        "t_end": None,
        "idas_steps": None,
        **_empty_metrics(),
        "success": False,
        "error": f"{type(exc).__name__}: {exc}",
    }


@interrupts_as_themselves
def run_sweep(
    specs: Sequence[RunSpec],
    out: str | Path | None = None,
    *,
    backend: str = "process",
    workers: int | None = None,
    scheduler: str | None = None,
    journal: str | Path | None = None,
    retry_failed: bool = False,
    progress: bool = True,
    runner: Callable[[RunSpec], dict[str, Any]] = run_one,
    batch_size: int | None = None,
) -> Any:
    """Run a sweep, resuming from its journal, and return (and write) its table.

    Parameters
    ----------
    specs : sequence of RunSpec
        From :func:`plan_sweep`; run ids must be unique.
    out : str or pathlib.Path, optional
        Results file (``.parquet`` or ``.csv``), written atomically at the end.
    backend : {"inprocess", "process", "dask"}
    workers : int, optional
        Processes of the pool or of the LocalCluster (default: the CPU count for ``process``,
        2 for a LocalCluster). Ignored when ``scheduler`` is given.
    scheduler : str, optional
        Address of a running Dask scheduler (``tcp://host:8786``); ``backend="dask"`` only.
    journal : str or pathlib.Path, optional
        Directory of the per-run files; ``<out>.parts`` by default. Without ``out`` and
        ``journal`` nothing is written (and an interrupted sweep cannot resume).
    retry_failed : bool
        Run again the runs that the journal records as failed.
    progress : bool
        Show a tqdm progress bar.
    runner : callable
        ``runner(spec) -> row``; :func:`run_one` by default (another runner must be picklable
        by reference for the ``process`` and ``dask`` backends).
    batch_size : int, optional
        Runs per task of the ``process`` and ``dask`` backends
        (:func:`hedgedyn.studies.batch.run_batch`; default about four batches per worker, at
        most 32 runs). The runs of a batch reach the journal together when it finishes.

    Returns
    -------
    pyarrow.Table
        One row per spec, in the order of ``specs``, with the columns :data:`COLUMNS`.

    Raises
    ------
    hedgedyn.errors.InputError
        On an unknown backend, a ``scheduler`` without ``backend="dask"``, duplicate run ids,
        a bad ``out`` extension, or an ``out`` or journal that cannot be written (checked
        before any run).
    hedgedyn.errors.SweepError
        If the process pool breaks (a worker died); the finished runs stay in the journal.
    SweepInterrupted
        On Ctrl-C (a :class:`KeyboardInterrupt`): how many runs the journal kept; the same
        call resumes from them.

    Notes
    -----
    The ``process`` backend's workers end with the calling process, even when it is killed
    with SIGKILL (``prctl(PR_SET_PDEATHSIG)`` on Linux, a parent watch elsewhere), so a
    killed sweep leaves no process behind.
    """
    if workers is not None:
        workers = positive_int(workers, "workers")
    if batch_size is not None:
        batch_size = positive_int(batch_size, "batch_size")
    if backend not in BACKENDS:
        raise InputError(f"backend must be one of {BACKENDS}, got {backend!r}")
    if scheduler is not None and backend != "dask":
        raise InputError(f"scheduler={scheduler!r} needs backend='dask', got {backend!r}")
    if workers is not None and (isinstance(workers, bool) or int(workers) < 1):
        raise InputError(f"workers must be a positive integer, got {workers!r}")
    specs = list(specs)
    ids = [s.run_id for s in specs]
    if len(set(ids)) != len(ids):
        raise InputError("the specs contain duplicate runs (equal run ids)")
    out_path = None if out is None else Path(out)
    if out_path is not None:
        _format(out_path)
        check_output_path(out_path, what="results file")
    jdir = (
        Path(journal)
        if journal is not None
        else (journal_dir(out_path) if out_path is not None else None)
    )
    if jdir is not None:
        check_output_dir(jdir, what="journal folder")
    rows: dict[str, dict[str, Any]] = {}
    if jdir is not None:
        wanted = set(ids)
        rows = {k: v for k, v in read_journal(jdir).items() if k in wanted}
        if retry_failed:
            rows = {k: v for k, v in rows.items() if v.get("success")}
    todo = [s for s in specs if s.run_id not in rows]
    bar = _progress(len(specs), len(specs) - len(todo), progress)

    def done(spec: RunSpec, row: dict[str, Any]) -> None:
        if row.get("run_id") != spec.run_id:
            row = _failed_row(spec, ValueError(f"runner returned a row for {row.get('run_id')}"))
        if jdir is not None:
            make_output_dir(jdir, what="journal folder")
            _write_part(jdir, row)
        rows[spec.run_id] = row
        bar.update(1)

    try:
        if todo:
            if backend == "inprocess":
                _run_inprocess(todo, runner, done)
            else:
                _run_batched(todo, runner, done, backend, workers, scheduler, batch_size)
    except KeyboardInterrupt as exc:
        if isinstance(exc, SweepInterrupted):
            raise
        raise SweepInterrupted(len(rows) if jdir is not None else 0, len(specs), jdir) from None
    finally:
        bar.close()
    table = _to_table([rows[i] for i in ids])
    if out_path is not None:
        write_table(table, out_path)
    return table
