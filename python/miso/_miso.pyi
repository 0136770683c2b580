"""Types of ``miso._miso``, the compiled part of the package (its private building blocks,
and the exception classes that :mod:`miso` re-exports)."""

from os import PathLike
from typing import Any, Dict, List, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt

_Path = Union[str, "PathLike[str]"]
# A file: a path, or (name, bytes) of a file in memory.
_File = Union[_Path, Tuple[str, bytes]]
_Floats = npt.NDArray[np.float64]
# In-memory samples: one 1-D array per column, or a C-ordered (rows, channels) array.
_Columns = Union[Sequence[_Floats], _Floats]

STATE_MAGIC: bytes
STATE_FORMAT_VERSION: int

class MisoError(ValueError):
    """Bad input to miso: the base of its errors, never raised itself."""

    path: Optional[str]
    line: Optional[int]
    column: Optional[int]
    offset: Optional[int]
    channel: Optional[str]
    sample: Optional[int]
    option: Optional[str]

class FormatError(MisoError): ...
class TruncatedError(FormatError): ...
class ChannelError(MisoError): ...
class OptionError(MisoError): ...
class DataError(MisoError): ...
class InternalError(MisoError): ...
class FileError(MisoError, OSError): ...
class MissingFileError(FileError, FileNotFoundError): ...

class Summary:
    def rows(
        self, lo: float, hi: float
    ) -> List[Tuple[str, float, float, float, float, float, float, float, int, int]]: ...

class Accumulator:
    def __init__(self, fs: float, channels: int, welch: Dict[str, Any]) -> None: ...
    def push(self, block: npt.NDArray[np.float64]) -> None: ...
    def merge(self, other: "Accumulator") -> None: ...
    def copy(self) -> "Accumulator": ...
    def to_bytes(self) -> bytes: ...
    @staticmethod
    def from_bytes(data: bytes) -> "Accumulator": ...
    def choose(
        self,
        names: Sequence[str],
        inputs: Optional[Sequence[Union[int, str]]] = None,
        output: Optional[Union[int, str]] = None,
        source: str = "<accumulator>",
    ) -> Tuple[List[int], int]: ...
    def analyse(
        self,
        inputs: Sequence[int],
        output: int,
        names: Sequence[str],
        level: float,
        source: Optional[str] = None,
    ) -> Dict[str, Any]: ...
    @property
    def channels(self) -> int: ...
    @property
    def segments(self) -> int: ...
    @property
    def samples(self) -> int: ...
    @property
    def settings(self) -> Dict[str, Any]: ...

def spectral_matrix(
    x: npt.NDArray[np.float64], fs: float, welch: Dict[str, Any]
) -> Tuple[_Floats, npt.NDArray[np.complex128]]: ...
def analyse_table(
    columns: _Columns,
    names: Sequence[str],
    source: str,
    fs: Optional[float],
    welch: Dict[str, Any],
    level: float,
    inputs: Optional[Sequence[str]] = None,
    output: Optional[str] = None,
    derive: Sequence[Tuple[str, str]] = (),
    stated_fs: Optional[float] = None,
) -> Tuple[List[str], Dict[str, Any], List[str]]: ...
def stream_coherence(
    file: _File,
    read: Dict[str, Any],
    welch: Dict[str, Any],
    inputs: Optional[Sequence[str]] = None,
    output: Optional[str] = None,
    level: Optional[float] = None,
    threads: Optional[int] = None,
    derive: Sequence[Tuple[str, str]] = (),
) -> Tuple[Dict[str, Any], Any]: ...
def stream_columns(
    file: _File,
    read: Dict[str, Any],
    welch: Dict[str, Any],
    columns: Optional[Sequence[str]] = None,
    threads: Optional[int] = None,
    derive: Sequence[Tuple[str, str]] = (),
) -> Tuple[Dict[str, Any], bytes]: ...
def read_file(file: _File, read: Dict[str, Any]) -> Dict[str, Any]: ...

class FrfEstimate:
    @property
    def inputs(self) -> List[str]: ...
    @property
    def outputs(self) -> List[str]: ...
    def info(self) -> Dict[str, Any]: ...
    def columns(self) -> List[Tuple[str, _Floats]]: ...
    @staticmethod
    def parts() -> List[str]: ...
    def uff_bytes(
        self,
        binary: bool = False,
        with_coherence: bool = False,
        nodes: Sequence[Tuple[str, int, int]] = (),
    ) -> bytes: ...

def frf_file(
    file: _File,
    read: Dict[str, Any],
    welch: Dict[str, Any],
    inputs: Sequence[str],
    outputs: Sequence[str],
    estimator_name: str,
    level: float,
    derive: Sequence[Tuple[str, str]] = (),
) -> FrfEstimate: ...
def frf_table(
    columns: _Columns,
    names: Sequence[str],
    source: str,
    fs: Optional[float],
    welch: Dict[str, Any],
    inputs: Sequence[str],
    outputs: Sequence[str],
    estimator_name: str,
    level: float,
    derive: Sequence[Tuple[str, str]] = (),
    stated_fs: Optional[float] = None,
) -> FrfEstimate: ...
def tacho_rpm(
    x: _Floats, fs: float, pulses_per_rev: int, level: Optional[float] = None
) -> _Floats: ...
_RunupData = Tuple[Any, ...]
_SpeedArgs = Tuple[str, Optional[int], Optional[float]]
def rpm_map(
    data: _RunupData,
    welch: Dict[str, Any],
    inputs: Sequence[str],
    output: str,
    speed: _SpeedArgs,
    rpm_step: float,
    rpm_range: Optional[Tuple[float, float]],
    samples_per_rev: Optional[int],
    level: float,
    derive: Sequence[Tuple[str, str]] = (),
) -> Tuple[str, List[Tuple[str, npt.NDArray[Any]]]]: ...
def orders(
    data: _RunupData,
    welch: Dict[str, Any],
    columns: Sequence[str],
    speed: _SpeedArgs,
    orders: Sequence[float],
    rpm_step: float,
    rpm_range: Optional[Tuple[float, float]],
    amplitude: str,
    samples_per_rev: int,
    revolutions: int,
    spectrum: bool,
    derive: Sequence[Tuple[str, str]] = (),
) -> Tuple[str, List[Tuple[str, npt.NDArray[Any]]]]: ...
