"""Velodyne VLP-16 data packets: encode and decode. One module, used by both sides (emulator sender, backend receiver).

Packet layout (VLP-16 user manual, "Data Packet Format", single-return mode), 1206 bytes of UDP payload:
    12 data blocks x 100 bytes:
        uint16 LE flag 0xFFEE
        uint16 LE azimuth of the block's first firing, hundredths of a degree, 0..35999
        32 channels x 3 bytes: uint16 LE distance in 2 mm units (0 = no return), uint8 calibrated reflectivity 0..255
            channels 0..15 = firing sequence 0 (laser ids 0..15), channels 16..31 = firing sequence 1
    uint32 LE timestamp, microseconds past the top of the hour
    uint8 return mode (0x37 strongest, 0x38 last, 0x39 dual), uint8 product id (0x22 VLP-16)

Return modes: strongest and last have the layout above. In dual mode the blocks come in pairs with the same azimuth,
the first holding the last return of each channel and the second the strongest (or, when the last return is the
strongest, the second strongest; identical data when there was one return). Decoding keeps, per channel, the
stronger of the pair: exactly what strongest mode reports, so the intensity maps (eq. 4) see one return per firing
in every mode (dual returns kept as they come would double every intensity sum). Any other mode byte, or the
product id of another Velodyne model (other laser angles), is a PacketError naming it.

Decoding follows the manual's "precise azimuth" and calibration:
- lasers fire 2.304 us apart, sequences 55.296 us apart, a block lasts 110.592 us, so channel (sequence s, laser i)
  of block b points at  azimuth_b + gap_b * (s * 55.296 + i * 2.304) / 110.592,  gap_b being the azimuth step to the
  next block (for the last block of a packet: the previous block's step);
- each laser has a fixed elevation omega_i (LASER_ELEVATION_DEG) and a vertical beam-origin offset vc_i
  (LASER_VERTICAL_OFFSET_M, the manual's "vertical correction"):
      x = R cos(omega) cos(alpha),  y = -R cos(omega) sin(alpha),  z = R sin(omega) + vc_i.
Frames: points are in the SENSOR frame, ROS convention (x forward, y left, z up), as velodyne_pointcloud and
velodyne-decoder publish them (the manual's own frame has Y forward, X right, alpha clockwise from Y).

Encoding (the emulator's side) inverts that exactly for arbitrary points: each column (points of one azimuth) goes
into the first firing sequence of a block whose NEXT block is an empty filler 0.01 deg further, so the per-laser
timing drift stays below 0.0032 deg; the range is the projection of the point onto the laser's beam from its own
origin. A simulator that casts every beam from the sensor centre (no vc_i) round-trips within
``round_trip_bound_m``: 1 mm of range quantisation, 0.0082 deg of arc, plus |vc_i| <= 11.2 mm of beam-origin offset.
A sweep of 900 columns takes 150 packets (a real VLP-16 at 10 Hz sends about 76). Decoders that assume uniform
rotation instead of per-block steps (velodyne-decoder does) read the emulator's stream with up to 0.06 deg of azimuth
error; on a real sensor's uniform stream both agree (tests/integration/test_vlp16.py checks ours against velodyne-decoder).
"""

from __future__ import annotations

import math
import struct

import numpy as np

PACKET_SIZE = 1206
BLOCKS_PER_PACKET = 12
LASERS = 16
BLOCK_FLAG = 0xEEFF  # bytes FF EE on the wire, read as little-endian uint16 -> 0xEEFF
RETURN_MODE_STRONGEST = 0x37
RETURN_MODE_LAST = 0x38
RETURN_MODE_DUAL = 0x39
RETURN_MODES = {RETURN_MODE_STRONGEST: "strongest", RETURN_MODE_LAST: "last", RETURN_MODE_DUAL: "dual"}
PRODUCT_ID_VLP16 = 0x22   # also the Puck LITE
# Velodyne models whose packets look the same but whose lasers point elsewhere: refused rather than mis-decoded.
OTHER_PRODUCTS = {0x21: "HDL-32E", 0x24: "Puck Hi-Res", 0x28: "VLP-32C"}
DISTANCE_UNIT_M = 0.002
MAX_DISTANCE_M = 65535 * DISTANCE_UNIT_M
DEFAULT_PORT = 2368

# Vertical angle of laser id 0..15 (VLP-16 manual, table "Laser ID and vertical angle"); interleaved.
LASER_ELEVATION_DEG = np.array([-15, 1, -13, 3, -11, 5, -9, 7, -7, 9, -5, 11, -3, 13, -1, 15], dtype=np.float64)
# Vertical correction of each laser's beam origin (same table, mm -> m).
LASER_VERTICAL_OFFSET_M = np.array([11.2, -0.7, 9.7, -2.2, 8.1, -3.7, 6.6, -5.1, 5.1, -6.6, 3.7, -8.1, 2.2, -9.7,
                                    0.7, -11.2]) / 1000.0
CHANNEL_TIME_US = 2.304
SEQUENCE_TIME_US = 55.296
BLOCK_TIME_US = 2 * SEQUENCE_TIME_US
# Fraction of the block-to-block azimuth step at which each of the 32 channels fires.
_CHANNEL_FRACTION = (np.repeat([0.0, SEQUENCE_TIME_US], LASERS) + np.tile(np.arange(LASERS) * CHANNEL_TIME_US, 2)) \
    / BLOCK_TIME_US
FILLER_STEP = 1   # hundredths of a degree between a column's block and the empty filler block after it

_BLOCK = np.dtype([("flag", "<u2"), ("azimuth", "<u2"), ("channels", [("distance", "<u2"), ("reflectivity", "u1")], (32,))])
_PACKET = np.dtype([("blocks", _BLOCK, (BLOCKS_PER_PACKET,)), ("timestamp_us", "<u4"), ("return_mode", "u1"),
                    ("product_id", "u1")])
assert _PACKET.itemsize == PACKET_SIZE


class PacketError(ValueError):
    """A datagram is not a VLP-16 data packet."""


def laser_for_elevation(elevation_deg: np.ndarray) -> np.ndarray:
    """(N,) laser id whose fixed vertical angle is nearest to each elevation (deg)."""
    return np.abs(np.asarray(elevation_deg)[:, None] - LASER_ELEVATION_DEG[None, :]).argmin(axis=1)


def encode_sweep(points: np.ndarray, timestamp_us: int = 0) -> list[bytes]:
    """Encode one sweep into VLP-16 data packets.

    Args:
        points: (N, 4) x, y, z (m, sensor frame, x forward y left z up) and intensity 0..255. Each point goes to the
            laser whose elevation (seen from the sensor centre) is nearest. Points beyond MAX_DISTANCE_M, at zero
            range, or with a non-finite value are dropped (a VLP-16 reports no return).
        timestamp_us: microseconds past the hour written into every packet (wrapped to the hour).

    Returns:
        packets in azimuth order 0..360 deg, each PACKET_SIZE bytes.
    """
    pts = np.asarray(points, dtype=np.float64).reshape(-1, 4)
    pts = pts[np.all(np.isfinite(pts), axis=1)]
    x, y, z, intensity = pts.T
    rng = np.sqrt(x * x + y * y + z * z)
    keep = (rng > DISTANCE_UNIT_M) & (rng < MAX_DISTANCE_M)
    x, y, z, intensity, rng = x[keep], y[keep], z[keep], intensity[keep], rng[keep]
    laser = laser_for_elevation(np.degrees(np.arcsin(np.clip(z / np.maximum(rng, 1e-9), -1, 1))))
    azimuth = np.round(np.degrees(np.arctan2(-y, x)) % 360.0 * 100.0).astype(np.int64) % 36000
    # Range along laser i's beam from its own origin (0, 0, vc_i): the decoded point is the nearest beam point.
    omega = np.radians(LASER_ELEVATION_DEG[laser])
    alpha = np.radians(azimuth / 100.0)
    dz = z - LASER_VERTICAL_OFFSET_M[laser]
    along = np.cos(omega) * (x * np.cos(alpha) - y * np.sin(alpha)) + np.sin(omega) * dz
    distance = np.clip(np.round(along / DISTANCE_UNIT_M), 1, 65535).astype(np.uint16)
    refl = np.clip(np.round(intensity), 0, 255).astype(np.uint8)

    # Columns: one per distinct azimuth; a repeated laser at the same azimuth opens a new column (sorted by laser
    # within an azimuth, so "laser <= previous laser" marks it).
    order = np.lexsort((laser, azimuth))
    azimuth, laser, distance, refl = azimuth[order], laser[order], distance[order], refl[order]
    new_column = np.ones(len(azimuth), bool)
    new_column[1:] = (azimuth[1:] != azimuth[:-1]) | (laser[1:] <= laser[:-1])
    column = np.cumsum(new_column) - 1
    n = int(column[-1]) + 1 if len(column) else 0
    if n == 0:
        return []
    col_az = azimuth[new_column]
    # Blocks: column k at block 2k, its filler at 2k + 1 (FILLER_STEP further); 6 columns per packet.
    count = -(-n // (BLOCKS_PER_PACKET // 2))
    block_az = np.empty(count * BLOCKS_PER_PACKET, np.int64)
    block_dist = np.zeros((count * BLOCKS_PER_PACKET, 2 * LASERS), np.uint16)
    block_refl = np.zeros((count * BLOCKS_PER_PACKET, 2 * LASERS), np.uint8)
    block_az[0:2 * n:2] = col_az
    block_az[1:2 * n:2] = (col_az + FILLER_STEP) % 36000
    block_az[2 * n:] = (col_az[-1] + FILLER_STEP) % 36000   # padding: no returns, no wrap inside the packet
    block_dist[2 * column, laser] = distance
    block_refl[2 * column, laser] = refl
    packets = np.zeros(count, dtype=_PACKET)
    packets["timestamp_us"] = int(timestamp_us) % 3_600_000_000
    packets["return_mode"] = RETURN_MODE_STRONGEST
    packets["product_id"] = PRODUCT_ID_VLP16
    blocks = packets["blocks"]
    blocks["flag"] = BLOCK_FLAG
    blocks["azimuth"] = block_az.reshape(count, BLOCKS_PER_PACKET)
    blocks["channels"]["distance"] = block_dist.reshape(count, BLOCKS_PER_PACKET, 2 * LASERS)
    blocks["channels"]["reflectivity"] = block_refl.reshape(count, BLOCKS_PER_PACKET, 2 * LASERS)
    raw = packets.tobytes()
    return [raw[k * PACKET_SIZE:(k + 1) * PACKET_SIZE] for k in range(count)]


def _block_steps(az: np.ndarray) -> np.ndarray:
    """(P, B) azimuth step (hundredths) from each block to the next; a packet's last block repeats the step
    before it (the manual's rule for the precise azimuth)."""
    gaps = (np.roll(az, -1, axis=1) - az) % 36000.0
    gaps[:, -1] = gaps[:, -2]
    return gaps


def _packets(datas: list[bytes]) -> np.ndarray:
    """The datagrams as a (P,) _PACKET array, after checking size, block flags, return mode and product id."""
    for data in datas:
        if len(data) != PACKET_SIZE:
            raise PacketError(f"expected a {PACKET_SIZE}-byte VLP-16 data packet, got {len(data)} bytes")
    packets = np.frombuffer(b"".join(datas), dtype=_PACKET)
    if np.any(packets["blocks"]["flag"] != BLOCK_FLAG):
        raise PacketError("data block without the 0xFFEE flag")
    for mode in np.unique(packets["return_mode"]):
        if int(mode) not in RETURN_MODES:
            known = ", ".join(f"0x{code:02x} {name}" for code, name in RETURN_MODES.items())
            raise PacketError(f"return mode byte 0x{int(mode):02x} is none of the VLP-16's ({known})")
    for product in np.unique(packets["product_id"]):
        if int(product) in OTHER_PRODUCTS:
            raise PacketError(f"product id 0x{int(product):02x} is a {OTHER_PRODUCTS[int(product)]}, not a VLP-16: "
                              "its lasers point at other elevations than this decoder's")
    return packets


def _firings(packets: np.ndarray) -> list[tuple[np.ndarray, np.ndarray, np.ndarray]]:
    """(azimuth (P, B) hundredths, distance (P, B, 32) raw units, reflectivity (P, B, 32)) of the packets, in one
    group when they share a layout (one packet per group if single- and dual-return packets are mixed, as around a
    mode change): B = 12 blocks for strongest and last mode; B = 6 for dual mode, each block pair reduced to
    the stronger return of every channel (the module docstring)."""
    dual = packets["return_mode"] == RETURN_MODE_DUAL
    runs = [packets] if dual.all() or not dual.any() else [packets[k:k + 1] for k in range(len(packets))]
    out = []
    for run in runs:
        blocks = run["blocks"]
        if run["return_mode"][0] != RETURN_MODE_DUAL:
            out.append((blocks["azimuth"].astype(np.float64), blocks["channels"]["distance"],
                        blocks["channels"]["reflectivity"]))
            continue
        pairs = blocks.reshape(len(run), BLOCKS_PER_PACKET // 2, 2)
        channels = pairs["channels"]                                                 # (P, 6, 2, 32)
        second = channels["reflectivity"][:, :, 1] >= channels["reflectivity"][:, :, 0]
        out.append((pairs["azimuth"][:, :, 0].astype(np.float64),
                    np.where(second, channels["distance"][:, :, 1], channels["distance"][:, :, 0]),
                    np.where(second, channels["reflectivity"][:, :, 1], channels["reflectivity"][:, :, 0])))
    return out


def decode_packets(datas) -> np.ndarray:
    """Decode several data packets at once (vectorised); see decode_packet. Returns (M, 4) float32."""
    datas = list(datas)
    return _points(_firings(_packets(datas))) if datas else np.zeros((0, 4), np.float32)


def azimuth_step_deg(datas) -> float | None:
    """Angle (degrees) between a laser's consecutive firings in these packets, or None with fewer than two.

    The median spacing of the firing sequences that returned anything: a spinning VLP-16 fires two sequences per
    block, the second half a block step later (0.2 deg at 10 Hz, 1800 a revolution; a dual-return block pair is
    one block here); the emulator's stream puts one column in each block's first sequence and an empty filler
    block after it, so counting blocks would mislead. Sequences with no return (sky) leave gaps, which the median
    passes over."""
    datas = list(datas)
    return _step_deg(_firings(_packets(datas))) if datas else None


def decode_sweep(datas) -> tuple[np.ndarray, float | None]:
    """``(decode_packets(datas), azimuth_step_deg(datas))`` from one parse of the packets (the receiver's call,
    once per sweep)."""
    datas = list(datas)
    if not datas:
        return np.zeros((0, 4), np.float32), None
    firings = _firings(_packets(datas))
    return _points(firings), _step_deg(firings)


def _points(firings) -> np.ndarray:
    omega = np.radians(np.tile(LASER_ELEVATION_DEG, 2))
    offset = np.tile(LASER_VERTICAL_OFFSET_M, 2)
    points = []
    for az, raw_distance, reflectivity in firings:
        gaps = _block_steps(az)
        azimuth = (az[..., None] + gaps[..., None] * _CHANNEL_FRACTION) % 36000.0     # (P, B, 32) hundredths
        distance = raw_distance.astype(np.float64) * DISTANCE_UNIT_M
        alpha = np.radians(azimuth / 100.0)
        horiz = distance * np.cos(omega)
        x, y, z = horiz * np.cos(alpha), -horiz * np.sin(alpha), distance * np.sin(omega) + offset
        valid = distance > 0
        points.append(np.stack([x[valid], y[valid], z[valid], reflectivity[valid].astype(np.float32)], axis=1))
    return np.concatenate(points).astype(np.float32)


def _step_deg(firings) -> float | None:
    columns = []
    for az, distance, _ in firings:
        gaps = _block_steps(az)
        returned = distance > 0                                                      # (P, B, 32)
        first, second = returned[..., :LASERS].any(-1), returned[..., LASERS:].any(-1)
        columns += [az[first], (az + gaps / 2.0)[second]]
    columns = np.unique(np.round(np.concatenate(columns)).astype(np.int64) % 36000)  # hundredths of a degree
    if len(columns) < 2:
        return None
    return float(np.median(np.diff(columns))) / 100.0


def decode_packet(data: bytes) -> tuple[np.ndarray, int]:
    """Decode one data packet.

    Returns:
        points: (M, 4) float32 x, y, z (m, sensor frame, ROS convention) and intensity 0..255, in firing order;
            channels with no return (distance 0) are left out.
        timestamp_us: microseconds past the hour.
    Raises:
        PacketError: wrong size or a block without the 0xFFEE flag.
    """
    points = decode_packets([data])
    (timestamp_us,) = struct.unpack_from("<I", data, BLOCKS_PER_PACKET * 100)
    return points, int(timestamp_us)


def check_packet(data: bytes) -> None:
    """Raise PacketError unless ``data`` is a VLP-16 data packet (size, every block's flag, a VLP-16 return mode
    and not another model's product id)."""
    _packets([data])


def first_azimuth(data: bytes) -> int:
    """Azimuth (hundredths of a degree) of a packet's first block, without decoding the rest."""
    if len(data) != PACKET_SIZE:
        raise PacketError(f"expected a {PACKET_SIZE}-byte VLP-16 data packet, got {len(data)} bytes")
    flag, az = struct.unpack_from("<HH", data, 0)
    if flag != BLOCK_FLAG:
        raise PacketError("data block without the 0xFFEE flag")
    return az


def last_azimuth(data: bytes) -> int:
    """Azimuth (hundredths of a degree) of a packet's last block (padding blocks repeat the last real one)."""
    (az,) = struct.unpack_from("<H", data, (BLOCKS_PER_PACKET - 1) * 100 + 2)
    return az


def round_trip_bound_m(range_m: np.ndarray, laser: np.ndarray | None = None) -> np.ndarray:
    """Worst-case position error (m) of a point at ``range_m`` after encode + decode, for a point on one of the
    laser elevations seen from the sensor centre: half a distance unit, half an azimuth step plus the timing drift
    across a block (0.005 + 0.0032 deg of arc), plus that laser's beam-origin offset |vc_i| (all lasers' largest
    when ``laser`` is None) which a centre-cast point does not have."""
    offset = np.abs(LASER_VERTICAL_OFFSET_M).max() if laser is None else np.abs(LASER_VERTICAL_OFFSET_M[laser])
    return DISTANCE_UNIT_M / 2 + np.asarray(range_m) * math.radians(0.0082) + offset + 1e-6
