"""Readers of rig files: each gives the file's channels as named float arrays, and what the file
says of itself (sample rate, units). The ecosystem's readers do the parsing: pyarrow for CSV/TSV,
npTDMS for NI TDMS, scipy.io for MATLAB v5 and h5py for v7.3 (HDF5). The vendor text layout
(BEGIN_INFO / BEGIN_DATA blocks) has no library, so its small parser is here.

npTDMS and h5py are the ``rig-files`` extra: a command that needs one says what to install."""

from __future__ import annotations

import re
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..errors import InputError
from .channels import SUFFIX_FORMATS, FileSpec

EXTRA = "pip install 'rubsweep[rig-files]'"


@dataclass
class RawFile:
    """A rig file's channels: name -> float64 array (all the same length), in the file's order,
    with what the file says of itself."""

    path: str
    format: str
    columns: dict[str, np.ndarray]
    sample_rate_hz: float | None = None
    units: dict[str, str] = field(default_factory=dict)
    text: set[str] = field(default_factory=set)  # columns that hold text, not numbers

    def column(self, ref, what: str) -> np.ndarray:
        """A channel by name or index (what: the channels.toml key asking for it)."""
        if ref in self.text:
            raise InputError(f"channel {ref!r} holds text, not numbers (a decimal comma? give [file] decimal = \",\")",
                             self.path, what)
        names = list(self.columns)
        if isinstance(ref, int):
            if ref >= len(names):
                raise InputError(f"has {len(names)} channels; there is no channel {ref} (from 0)", self.path, what)
            return self.columns[names[ref]]
        if ref in self.columns:
            return self.columns[ref]
        short = [n for n in names if n.split("/")[-1] == ref]  # a TDMS channel by its own name
        if len(short) == 1:
            return self.columns[short[0]]
        have = ", ".join(names[:12]) + (" ..." if len(names) > 12 else "")
        raise InputError(f"has no channel {ref!r} (it has: {have})", self.path, what)


def detect_format(path: Path, spec: FileSpec) -> str:
    if spec.format is not None:
        return spec.format
    fmt = SUFFIX_FORMATS.get(path.suffix.lower())
    if fmt == "csv" or fmt is None:
        try:
            head = path.read_bytes()[:4096].decode("latin-1")
        except OSError as exc:
            raise InputError(f"cannot be read ({exc.strerror})", path) from None
        if "BEGIN_INFO" in head.upper() or "BEGIN_DATA" in head.upper():
            return "vendor_text"
    if fmt is None:
        raise InputError(f"unknown format of '{path.suffix}'; give [file] format (csv, tdms, mat, vendor_text)", path)
    return fmt


def read_raw(path: str | Path, spec: FileSpec) -> RawFile:
    p = Path(path)
    if not p.exists():
        raise InputError("no such file", p)
    if p.is_dir():
        raise InputError("is a directory, expected a rig file", p)
    fmt = detect_format(p, spec)
    raw = {"csv": _csv, "tdms": _tdms, "mat": _mat, "vendor_text": _vendor}[fmt](p, spec)
    lengths = {len(v) for v in raw.columns.values()}
    if not raw.columns:
        raise InputError("holds no channels", p)
    if len(lengths) != 1:
        raise InputError(f"channels of different lengths ({sorted(lengths)[:4]}): not one synchronous recording", p)
    return raw


def _csv(p: Path, spec: FileSpec) -> RawFile:
    import pyarrow as pa
    import pyarrow.csv as pacsv

    delim = spec.delimiter or ("\t" if p.suffix.lower() == ".tsv" else ",")
    try:
        table = pacsv.read_csv(
            p, read_options=pacsv.ReadOptions(encoding=spec.encoding, skip_rows=spec.skip_rows),
            parse_options=pacsv.ParseOptions(delimiter=delim),
            convert_options=pacsv.ConvertOptions(decimal_point=spec.decimal))
    except (pa.ArrowInvalid, pa.ArrowTypeError, UnicodeDecodeError, OSError) as exc:
        raise InputError(f"not a readable CSV file ({str(exc).strip().splitlines()[0]})", p) from None
    cols, text = {}, set()
    for name in table.column_names:
        col = table.column(name)
        if pa.types.is_floating(col.type) or pa.types.is_integer(col.type):
            cols[name] = col.to_numpy(zero_copy_only=False).astype(np.float64)
        else:
            text.add(name)
    return RawFile(str(p), "csv", cols, text=text)


def _tdms(p: Path, spec: FileSpec) -> RawFile:
    try:
        from nptdms import TdmsFile
    except ImportError:
        raise InputError(f"reading TDMS needs npTDMS: {EXTRA}", p) from None
    import logging

    log = logging.getLogger("nptdms")
    level = log.level
    log.setLevel(logging.ERROR)  # its warnings of a short last segment: said below as one line
    try:
        f = TdmsFile.read(p)
        cols, fs = {}, None
        for g in f.groups():
            for c in g.channels():
                data = np.asarray(c[:])
                if data.dtype.kind not in "fiu":
                    continue
                cols[f"{g.name}/{c.name}"] = data.astype(np.float64)
                inc = c.properties.get("wf_increment")
                if fs is None and inc:
                    fs = 1.0 / float(inc)
    except InputError:
        raise
    except Exception as exc:  # npTDMS raises many kinds on a truncated or foreign file
        raise InputError(f"not a readable TDMS file ({type(exc).__name__}: {str(exc).strip().splitlines()[0] if str(exc).strip() else 'truncated?'})", p) from None
    finally:
        log.setLevel(level)
    lengths = sorted({len(v) for v in cols.values()})
    if len(lengths) > 1:
        raise InputError(f"is not a complete TDMS file: its channels hold {', '.join(map(str, lengths))} samples (truncated?)", p)
    return RawFile(str(p), "tdms", cols, fs)


def _mat(p: Path, spec: FileSpec) -> RawFile:
    import scipy.io

    try:
        d = scipy.io.loadmat(p, squeeze_me=True)
        items = {k: v for k, v in d.items() if not k.startswith("__")}
    except NotImplementedError:  # MATLAB v7.3: HDF5
        items = _mat73(p)
    except Exception as exc:
        if _is_hdf5(p):
            items = _mat73(p)
        else:
            raise InputError(f"not a readable MATLAB file ({type(exc).__name__}: {str(exc).strip().splitlines()[0] if str(exc).strip() else 'truncated?'})", p) from None
    cols, fs = {}, None
    matrices = []
    for k, v in items.items():
        a = np.asarray(v)
        if a.dtype.kind not in "fiu":
            continue
        if a.ndim == 0:
            if k.lower() in ("fs", "sample_rate", "sample_rate_hz", "samplerate", "sampling_frequency"):
                fs = float(a)
            continue
        if a.ndim == 1:
            cols[k] = a.astype(np.float64)
        elif a.ndim == 2:
            matrices.append((k, a if a.shape[0] >= a.shape[1] else a.T))
    if not cols and len(matrices) == 1:  # one matrix of channels: its columns by index
        k, a = matrices[0]
        cols = {f"{k}[:, {j}]": a[:, j].astype(np.float64) for j in range(a.shape[1])}
    return RawFile(str(p), "mat", cols, fs)


def _is_hdf5(p: Path) -> bool:
    try:
        with open(p, "rb") as f:
            head = f.read(1024)
        return b"\x89HDF\r\n\x1a\n" in head
    except OSError:
        return False


def _mat73(p: Path) -> dict:
    try:
        import h5py
    except ImportError:
        raise InputError(f"is a MATLAB v7.3 (HDF5) file; reading it needs h5py: {EXTRA}", p) from None
    out = {}
    try:
        with h5py.File(p, "r") as f:
            for k, ds in f.items():
                if isinstance(ds, h5py.Dataset) and ds.dtype.kind in "fiu":
                    out[k] = np.asarray(ds[()]).T.squeeze()  # MATLAB stores column-major
    except Exception as exc:
        raise InputError(f"not a readable MATLAB v7.3 file ({type(exc).__name__}: {str(exc).strip().splitlines()[0] if str(exc).strip() else 'truncated?'})", p) from None
    return out


_RATE_KEYS = ("samplerate", "samplingrate", "samplingfrequency", "samplefrequency", "fs", "sample_rate", "sampling_rate")


def _vendor(p: Path, spec: FileSpec) -> RawFile:
    """A text export with an info block (key = value or key: value lines: the sample rate, the
    channel names and units) and a data block (one row of numbers per sample)."""
    try:
        text = p.read_bytes().decode(spec.encoding, errors="strict")
    except UnicodeDecodeError:
        raise InputError(f"is not {spec.encoding} text; give [file] encoding (e.g. \"latin-1\")", p) from None
    lines = text.splitlines()
    upper = [ln.strip().upper() for ln in lines]
    try:
        i0 = upper.index("BEGIN_INFO")
        i1 = upper.index("END_INFO", i0)
        d0 = upper.index("BEGIN_DATA")
    except ValueError:
        raise InputError("is not a vendor text export: it needs BEGIN_INFO ... END_INFO and BEGIN_DATA blocks", p) from None
    d1 = upper.index("END_DATA", d0) if "END_DATA" in upper[d0:] else len(lines)
    info = {}
    for ln in lines[i0 + 1:i1]:
        m = re.match(r"\s*([^=:]+?)\s*[=:]\s*(.*?)\s*$", ln)
        if m:
            info[m.group(1)] = m.group(2)
    fs = None
    names: dict[int, str] = {}
    units: dict[int, str] = {}
    for k, v in info.items():
        key = re.sub(r"[\s_]", "", k.lower())
        if key in {re.sub(r"[\s_]", "", r) for r in _RATE_KEYS}:
            m = re.match(r"([0-9.eE+-]+)\s*(k?Hz)?", v.replace(",", "."))
            if m:
                fs = float(m.group(1)) * (1000.0 if (m.group(2) or "").lower() == "khz" else 1.0)
        m = re.match(r"channel\s*(\d+)(name|unit|units)?$", k.strip().lower().replace(" ", ""))
        if m:
            idx = int(m.group(1))
            if m.group(2) in ("unit", "units"):
                units[idx] = v.strip()
            else:
                parts = [s.strip() for s in v.split(",")]
                names[idx] = parts[0]
                if len(parts) > 1 and parts[1]:
                    units[idx] = parts[1]
        if key in ("channels", "channelnames"):
            for j, s in enumerate(re.split(r"[;\t]", v)):
                if s.strip():
                    names[j + 1] = s.strip()
    rows = [ln for ln in lines[d0 + 1:d1] if ln.strip()]
    if not rows:
        raise InputError("has an empty BEGIN_DATA block", p)
    delim = spec.delimiter or ("\t" if "\t" in rows[0] else (";" if ";" in rows[0] else None))
    dec = spec.decimal
    try:
        data = np.array([[float(c.replace(dec, ".") if dec != "." else c) for c in (r.split(delim) if delim else r.split())]
                         for r in rows], dtype=np.float64)
    except ValueError as exc:
        raise InputError(f"has a data row that is not numbers ({exc})", p) from None
    except Exception:
        raise InputError("its data rows have different numbers of values (a truncated export?)", p) from None
    if data.ndim != 2:
        raise InputError("its data rows have different numbers of values (a truncated export?)", p)
    cols, unit_of = {}, {}
    for j in range(data.shape[1]):
        name = names.get(j + 1, f"channel{j + 1}")
        cols[name] = data[:, j]
        if j + 1 in units:
            unit_of[name] = units[j + 1]
    return RawFile(str(p), "vendor_text", cols, fs, unit_of)
