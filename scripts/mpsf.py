"""Reads one .mpsf frame (the binary layout of ../shared/spec/service.md): the helper of
scripts/validation_report.py and scripts/drop_report.py. Standard library only."""
import array, struct


def read_frame(path):
    """(t, x, z, p, kind) of a frame: floats as array('f'), kind as bytes (0 water)."""
    b = open(path, "rb").read()
    n = struct.unpack_from("<I", b, 8)[0]
    t = struct.unpack_from("<d", b, 16)[0]

    def arr(k):  # the k-th f32[N] block: x, z, u, w, pressure
        a = array.array("f")
        a.frombytes(b[24 + 4 * n * k: 24 + 4 * n * (k + 1)])
        return a

    return t, arr(0), arr(1), arr(4), b[24 + 20 * n: 24 + 21 * n]
