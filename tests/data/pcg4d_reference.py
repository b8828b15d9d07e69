"""Independent reference for src/rng.rs: prints the known answers used by tests/rng.rs."""
M = 0xFFFFFFFF


def pcg4d(v):
    x, y, z, w = [(t * 1664525 + 1013904223) & M for t in v]
    x = (x + y * w) & M; y = (y + z * x) & M; z = (z + x * y) & M; w = (w + y * z) & M
    x ^= x >> 16; y ^= y >> 16; z ^= z >> 16; w ^= w >> 16
    x = (x + y * w) & M; y = (y + z * x) & M; z = (z + x * y) & M; w = (w + y * z) & M
    return [x, y, z, w]


def lowbias32(x):
    x ^= x >> 16; x = (x * 0x7FEB352D) & M; x ^= x >> 15; x = (x * 0x846CA68B) & M; x ^= x >> 16
    return x


def hash4(key):
    return lowbias32(pcg4d(key)[0])


for key in ([0, 0, 0, 0], [1, 2, 3, 4], [42, 7, 1000, 3], [M, M, M, M]):
    print(key, "pcg4d", ["0x%08x" % t for t in pcg4d(key)], "hash", "0x%08x" % hash4(key))
