"""VTK XML files that ParaView's default readers open: PolyData (.vtp) and a time collection (.pvd).

The data go in one appended block of raw little-endian binary (each array preceded by its byte
count as UInt64: VTK's `header_type="UInt64"`), written with numpy alone: no VTK library is
needed to write them, and they are about as small and fast as the arrays themselves. These files
are derived (`dembond export` remakes them from results.h5), so a replace without fsync is enough:
a reader never sees a half-written file.
"""

from __future__ import annotations

import os
from pathlib import Path
from xml.sax.saxutils import quoteattr

import numpy as np

from dembond.io.atomic import temp_path_for

_VTK_TYPES = {np.dtype(np.float64): "Float64", np.dtype(np.float32): "Float32", np.dtype(np.int64): "Int64",
              np.dtype(np.int32): "Int32", np.dtype(np.int8): "Int8", np.dtype(np.uint8): "UInt8"}
CELL_KINDS = ("Verts", "Lines", "Polys")


def _replace(path: Path, data: bytes) -> None:
    tmp = temp_path_for(path)
    with open(tmp, "wb") as f:
        f.write(data)
    os.replace(tmp, path)


class _Appended:
    """Arrays laid end to end in the appended block; each returns its DataArray element."""

    def __init__(self):
        self.blocks: list[bytes] = []
        self.offset = 0

    def array(self, values, name: str | None = None) -> str:
        values = np.asarray(values)
        if values.dtype == np.bool_:
            values = values.astype(np.uint8)
        kind = _VTK_TYPES.get(values.dtype)
        if kind is None:  # other integer or float widths: the nearest 64-bit type
            values = values.astype(np.int64 if np.issubdtype(values.dtype, np.integer) else np.float64)
            kind = _VTK_TYPES[values.dtype]
        components = 1 if values.ndim == 1 else int(np.prod(values.shape[1:]))
        raw = np.ascontiguousarray(values, dtype=values.dtype.newbyteorder("<")).tobytes()
        self.blocks.append(np.uint64(len(raw)).astype("<u8").tobytes() + raw)
        named = f" Name={quoteattr(name)}" if name else ""
        element = (f'<DataArray type="{kind}"{named} NumberOfComponents="{components}" format="appended" '
                   f'offset="{self.offset}"/>')
        self.offset += len(self.blocks[-1])
        return element


def write_polydata(path, points: np.ndarray, cells: tuple[str, list] | None = None,
                   point_data: dict | None = None, cell_data: dict | None = None) -> Path:
    """A .vtp file: `points` [P, 3], at most one kind of cell (`("Verts" | "Lines" | "Polys",
    list of index arrays)`, all of one length: [C, k]), and named point and cell arrays
    ([P] or [P, c]; [C] or [C, c])."""
    path = Path(path)
    points = np.asarray(points, dtype=np.float64).reshape(-1, 3)
    block = _Appended()
    counts = dict.fromkeys(CELL_KINDS, 0)
    pieces = []
    for tag, data in (("PointData", point_data), ("CellData", cell_data)):
        arrays = "".join(block.array(v, name) for name, v in (data or {}).items())
        pieces.append(f"<{tag}>{arrays}</{tag}>")
    pieces.append(f"<Points>{block.array(points)}</Points>")
    if cells is not None:
        kind, connectivity = cells
        if kind not in CELL_KINDS:
            raise ValueError(f"cell kind must be one of {CELL_KINDS}, got {kind!r}")
        connectivity = np.asarray(connectivity, dtype=np.int64)
        connectivity = connectivity.reshape(connectivity.shape[0], -1) if connectivity.size else np.zeros((0, 1),
                                                                                                          np.int64)
        counts[kind] = connectivity.shape[0]
        offsets = np.arange(1, connectivity.shape[0] + 1, dtype=np.int64) * connectivity.shape[1]
        pieces.append(f"<{kind}>{block.array(connectivity.ravel(), 'connectivity')}"
                      f"{block.array(offsets, 'offsets')}</{kind}>")
    piece_attrs = (f'NumberOfPoints="{points.shape[0]}" NumberOfVerts="{counts["Verts"]}" '
                   f'NumberOfLines="{counts["Lines"]}" NumberOfStrips="0" NumberOfPolys="{counts["Polys"]}"')
    head = ('<?xml version="1.0"?>\n<VTKFile type="PolyData" version="1.0" byte_order="LittleEndian" '
            f'header_type="UInt64">\n<PolyData>\n<Piece {piece_attrs}>\n' + "\n".join(pieces)
            + '\n</Piece>\n</PolyData>\n<AppendedData encoding="raw">\n_')
    _replace(path, head.encode("ascii") + b"".join(block.blocks) + b"\n</AppendedData>\n</VTKFile>\n")
    return path


def write_collection(path, entries) -> Path:
    """A .pvd time collection: `entries` are (time, file) pairs, files relative to the .pvd's folder."""
    path = Path(path)
    rows = "\n".join(f'<DataSet timestep="{float(t)!r}" group="" part="0" file={quoteattr(str(name))}/>'
                     for t, name in entries)
    text = ('<?xml version="1.0"?>\n<VTKFile type="Collection" version="0.1" byte_order="LittleEndian">\n'
            f"<Collection>\n{rows}\n</Collection>\n</VTKFile>\n")
    _replace(path, text.encode("utf-8"))
    return path
