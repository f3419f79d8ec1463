"""Writing and reading results: NetCDF for any result, CSV for a single run.

Files are written atomically: into a temporary file beside the target
(``.<name>.<pid>.part``), then renamed, so a crash never leaves a half-written
result under the real name; a temporary file left by a process that no longer runs
(``kill -9`` mid-write) is removed by the next write of the same result. Results
get the permissions of any new file (``0666`` less the umask). CSV numbers are
written with 17 significant digits, so they read back as the same doubles.
"""

from __future__ import annotations

import os
import tempfile
from pathlib import Path
from typing import TYPE_CHECKING

from .errors import ParameterError

if TYPE_CHECKING:
    import xarray as xr

FORMATS = (".nc", ".csv")


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except (PermissionError, OSError):
        return True  # someone else's, or cannot tell: leave it
    return True


def _sweep_stale(path: Path) -> None:
    """Remove ``.<name>.<pid>.part`` files of ``path`` whose writer is gone."""
    for part in path.parent.glob(f".{path.name}.*.part"):
        pid = part.name[len(path.name) + 2:-len(".part")]
        if pid.isdigit() and int(pid) != os.getpid() and not _alive(int(pid)):
            part.unlink(missing_ok=True)


def _atomic(path: Path, write) -> Path:
    path.parent.mkdir(parents=True, exist_ok=True)
    _sweep_stale(path)
    tmp = path.parent / f".{path.name}.{os.getpid()}.part"
    umask = os.umask(0)
    os.umask(umask)
    try:
        write(str(tmp))
        os.chmod(tmp, 0o666 & ~umask)
        os.replace(tmp, path)
    except BaseException:
        tmp.unlink(missing_ok=True)
        raise
    return path


def _writable_folder(folder: Path, option: str, value) -> None:
    """Refuse ``folder`` unless it is, or can be made, a folder this process can write
    into: tried with a probe file in its nearest existing ancestor."""
    probe = folder
    while not probe.exists():
        if probe.parent == probe:
            break
        probe = probe.parent
    if not probe.is_dir():
        raise ParameterError(option, f"needs a folder, but {probe} is a file", str(value),
                             "choose a path whose folders are folders")
    try:
        fd, name = tempfile.mkstemp(prefix=".heavyhaul-probe.", dir=probe)
        os.close(fd)
        os.unlink(name)
    except OSError as exc:
        raise ParameterError(option, f"must be writable, but {probe} is not ({exc.strerror})",
                             str(value), "choose a folder you can write to") from None


def check_output(path: str | Path, option: str = "--out",
                 suffixes: tuple[str, ...] = FORMATS) -> Path:
    """Check an output file before any work starts: its suffix, not a folder, its folder
    writable (or creatable). Returns it as a Path; raises :class:`ParameterError`."""
    path = Path(path)
    if suffixes and path.suffix not in suffixes:
        raise ParameterError(option, f"must end in {' or '.join(suffixes)}", str(path),
                             f"e.g. {option} result{suffixes[0]}")
    if path.is_dir():
        raise ParameterError(option, "must be a file, not a folder", str(path),
                             f"e.g. {option} {path / ('result' + (suffixes or ('',))[0])}")
    if path.exists() and not os.access(path, os.W_OK):
        raise ParameterError(option, "must be writable", str(path), "choose another file")
    _writable_folder(path.parent, option, path)
    return path


def check_folder(path: str | Path, option: str = "--out-dir") -> Path:
    """Check an output folder before any work starts: a folder (or creatable), writable."""
    path = Path(path)
    if path.exists() and not path.is_dir():
        raise ParameterError(option, "must be a folder, not a file", str(path),
                             "choose a folder")
    _writable_folder(path, option, path)
    return path


def _netcdf_attrs(ds: xr.Dataset) -> xr.Dataset:
    import numpy as np

    ds = ds.copy()
    for k, v in list(ds.attrs.items()):
        if isinstance(v, bool):
            ds.attrs[k] = int(v)
        elif isinstance(v, np.ndarray):
            ds.attrs[k] = v.astype(np.float64)
    return ds


def save(ds: xr.Dataset, path: str | Path) -> Path:
    """Write ``ds`` to ``path`` (``.nc`` NetCDF-4, or ``.csv`` for a time history).

    >>> import heavyhaul as hh
    >>> hh.save(hh.simulate("paper", t_end=5.0), "run.nc")         # doctest: +SKIP
    PosixPath('run.nc')
    """
    import numpy as np

    path = check_output(path)
    if path.suffix == ".nc":
        return _atomic(path, lambda tmp: _netcdf_attrs(ds).to_netcdf(tmp, engine="netcdf4"))

    def write_csv(tmp):
        names = [k for k, v in ds.data_vars.items() if v.dims == ("t",)]
        cols = [ds["t"].values] + [ds[k].values for k in names]
        head = [f"# {k} = {v}" for k, v in ds.attrs.items() if not isinstance(v, np.ndarray)]
        head += [f"# {k} = {np.asarray(v, dtype=float).tolist()}" for k, v in ds.attrs.items()
                 if isinstance(v, np.ndarray)]
        units = ["t [s]"] + [f"{k} [{ds[k].attrs.get('units', '')}]" for k in names]
        with open(tmp, "w") as f:
            f.write("\n".join(h.replace("\n", " | ") for h in head) + "\n")
            f.write(",".join(units) + "\n")
            np.savetxt(f, np.column_stack(cols), delimiter=",", fmt="%.17g")

    return _atomic(path, write_csv)


def load(path: str | Path) -> xr.Dataset:
    """Read a result fully into memory: any NetCDF result, or a run's CSV (its
    ``# key = value`` lines become the attributes, ``name [unit]`` the variables).

    >>> run = load("run.nc"); run["Y"].attrs["units"]            # doctest: +SKIP
    'm'
    """
    import xarray as xr

    path = Path(path)
    if not path.exists():
        raise ParameterError("file", "must exist", str(path), "check the path")
    if path.suffix == ".csv":
        return _load_csv(path)
    if path.suffix != ".nc":
        raise ParameterError("file", "must be a heavyhaul result (.nc, or a run's .csv)",
                             str(path), "save the run as NetCDF, e.g. run.nc")
    try:
        with xr.open_dataset(path) as ds:
            return ds.load()
    except (OSError, ValueError) as exc:
        raise ParameterError("file", "must be a NetCDF result", str(path),
                             f"give a file heavyhaul wrote ({type(exc).__name__})") from None


def _value(text: str):
    import numpy as np

    for conv in (int, float):
        try:
            return conv(text)
        except ValueError:
            pass
    if text.startswith("[") and text.endswith("]"):
        try:
            return np.array([float(v) for v in text[1:-1].split(",") if v.strip()])
        except ValueError:
            pass
    return text


def _load_csv(path: Path) -> xr.Dataset:
    import numpy as np
    import xarray as xr

    attrs, skip = {}, 0
    with open(path) as f:
        for line in f:
            skip += 1
            if not line.startswith("# "):
                break
            key, _, value = line[2:].rstrip("\n").partition(" = ")
            attrs[key] = _value(value)
    columns = [c.strip() for c in line.split(",")]
    if "=" in line or not columns or not columns[0].startswith("t ["):
        raise ParameterError("file", "must be a run's CSV (# key = value lines, then t [s], "
                             "...)", str(path), "give a CSV that heavyhaul simulate wrote")
    try:
        data = np.loadtxt(path, delimiter=",", skiprows=skip, ndmin=2)
    except ValueError as exc:
        raise ParameterError("file", "must hold numbers under its header", str(path),
                             f"give a CSV that heavyhaul simulate wrote ({exc})") from None
    names = [c.split(" [")[0] for c in columns]
    units = [c.split(" [", 1)[1].rstrip("]") if " [" in c else "" for c in columns]
    ds = xr.Dataset({n: ("t", data[:, i], {"units": u})
                     for i, (n, u) in enumerate(zip(names, units)) if i},
                    coords={"t": ("t", data[:, 0], {"units": units[0]})}, attrs=attrs)
    return ds
