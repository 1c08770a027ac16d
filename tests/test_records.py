"""Measured records (CSV or HDF5 columns) are read whole or refused in one line that names
the file and the problem: a byte-order mark is no part of a name, a column named twice, a
file that is no record (its content is not echoed), a value no measurement has, a column
of two dimensions, bytes that are not text."""
import h5py
import numpy as np
import pytest

from hydrosize.errors import UserError
from hydrosize.records import read_columns

ROWS = "".join(f"{k / 100:g},{np.sin(k / 10):.6f},{np.cos(k / 10):.6f}\n" for k in range(50))


def test_a_byte_order_mark_is_not_part_of_the_first_columns_name(tmp_path):
    plain, marked = tmp_path / "plain.csv", tmp_path / "marked.csv"
    plain.write_text("t,u,v\n" + ROWS, encoding="utf-8")
    marked.write_text("t,u,v\n" + ROWS, encoding="utf-8-sig")    # as a spreadsheet exports it
    assert marked.read_bytes().startswith(b"\xef\xbb\xbf")
    _, a = read_columns(plain, ["t", "u", "v"])
    _, b = read_columns(marked, ["t", "u", "v"])
    assert all(np.array_equal(a[c], b[c]) for c in "tuv")


@pytest.mark.parametrize("content, message", [
    ("t,u,v,v\n" + ROWS.replace("\n", ",0\n"), "column 'v' is named 2 times in the header (fields 3, 4)"),
    ("root:x:0:0:root:/root:/bin/bash\ndaemon:x:1:1::/usr/sbin:/usr/sbin/nologin\n",
     "no column 't', 'u', 'v': not a record with a header row naming them (1 field(s) in its first line)"),
    ("t,u,v\n" + ROWS + "0.5,1e308,0\n", "column 'u' holds 1e+308 at data row 51; no measured value is beyond 1e+15"),
])
def test_a_csv_that_is_no_usable_record_is_refused_naming_the_file_and_the_problem(tmp_path, content, message):
    path = tmp_path / "record.csv"
    path.write_text(content)
    with pytest.raises(UserError) as error:
        read_columns(path, ["t", "u", "v"])
    assert str(error.value).startswith(f"{path}: ") and message in str(error.value), error.value
    assert "root:x" not in str(error.value) and "bash" not in str(error.value)   # no echo of a stranger's file


def test_bytes_that_are_not_text_and_hdf5_columns_that_are_not_one_series_are_refused(tmp_path):
    binary = tmp_path / "binary.csv"
    binary.write_bytes(b"t,u,v\n" + bytes(range(128, 256)) * 4)
    with pytest.raises(UserError, match="not a CSV text file"):
        read_columns(binary, ["t", "u", "v"])
    record = tmp_path / "record.h5"
    with h5py.File(record, "w") as f:
        f["t"] = np.arange(10.0)
        f["u"] = np.zeros((10, 2))
        f["v"] = np.array(["a"] * 10, dtype=h5py.string_dtype())
    with pytest.raises(UserError, match=r"column 'u' has shape \(10, 2\); a record's column is one series"):
        read_columns(record, ["t", "u"])
    with pytest.raises(UserError, match="dataset 'v' is not numbers"):
        read_columns(record, ["t", "v"])
