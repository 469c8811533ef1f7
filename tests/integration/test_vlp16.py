"""The VLP-16 packet path: the format round-trips, and what the emulator streams decodes to the simulator's points."""

import math
import socket
import time

import numpy as np
import pytest

from spot_vapor.driver import vlp16
from spot_vapor.driver.vlp16_receiver import Vlp16Receiver


def grid_sweep(seed=0, azimuth_count=900):
    """A sweep like the simulator's: 16 rings at the VLP-16 angles, evenly spaced azimuths, random ranges."""
    rng = np.random.default_rng(seed)
    az = np.arange(azimuth_count) * 2 * math.pi / azimuth_count
    el = np.radians(np.arange(-15, 16, 2))
    A, E = np.meshgrid(az, el, indexing="ij")
    R = rng.uniform(0.4, 90.0, A.shape)
    intensity = rng.integers(0, 256, A.shape).astype(float)
    return np.stack([R * np.cos(E) * np.cos(A), R * np.cos(E) * np.sin(A), R * np.sin(E), intensity], -1).reshape(-1, 4)


def nearest(decoded, original):
    """For each original point, the decoded point nearest to it and the distance."""
    d = np.linalg.norm(original[:, None, :3] - decoded[None, :, :3], axis=2) if len(original) < 2000 else None
    if d is None:
        from scipy.spatial import cKDTree

        dist, idx = cKDTree(decoded[:, :3]).query(original[:, :3])
        return dist, idx
    idx = d.argmin(axis=1)
    return d[np.arange(len(original)), idx], idx


def decode_all(packets):
    return np.concatenate([vlp16.decode_packet(p)[0] for p in packets])


def bound(points):
    """The documented round-trip bound for centre-cast points (range + laser)."""
    r = np.linalg.norm(points[:, :3], axis=1)
    laser = vlp16.laser_for_elevation(np.degrees(np.arcsin(points[:, 2] / r)))
    return vlp16.round_trip_bound_m(r, laser)


def test_sweep_round_trips_within_the_format_resolution():
    points = grid_sweep()
    packets = vlp16.encode_sweep(points, timestamp_us=1_234_567)
    assert all(len(p) == vlp16.PACKET_SIZE for p in packets)
    # One column per block plus its filler: 6 columns per packet.
    assert len(packets) == math.ceil(900 / 6)
    decoded = decode_all(packets)
    assert len(decoded) == len(points)
    assert np.array_equal(vlp16.decode_packets(packets), decoded)
    dist, idx = nearest(decoded, points)
    assert np.all(dist <= bound(points))
    assert np.array_equal(decoded[idx, 3], points[:, 3])
    assert vlp16.decode_packet(packets[0])[1] == 1_234_567


def test_uneven_azimuths_and_gaps_decode_within_the_bound():
    rng = np.random.default_rng(3)
    az = np.sort(rng.uniform(0, 2 * math.pi, 300))
    laser = rng.integers(0, 16, 300)
    el = np.radians(vlp16.LASER_ELEVATION_DEG[laser])
    r = rng.uniform(1, 50, 300)
    points = np.stack([r * np.cos(el) * np.cos(az), r * np.cos(el) * np.sin(az), r * np.sin(el),
                       rng.integers(0, 256, 300)], -1)
    decoded = decode_all(vlp16.encode_sweep(points))
    assert len(decoded) == len(points)
    dist, _ = nearest(decoded, points)
    assert np.all(dist <= bound(points))


def test_no_return_points_are_dropped_like_the_sensor_does():
    points = np.array([[0, 0, 0, 10], [200.0, 0, 0, 10], [np.nan, 1, 1, 10], [5.0, 0, 0, 77]])
    decoded = decode_all(vlp16.encode_sweep(points))
    assert decoded.shape == (1, 4)
    assert decoded[0, 0] == pytest.approx(5.0, abs=0.002) and decoded[0, 3] == 77


def test_a_datagram_that_is_not_a_data_packet_is_rejected():
    with pytest.raises(vlp16.PacketError):
        vlp16.decode_packet(b"\x00" * 100)
    bad = bytearray(vlp16.encode_sweep(grid_sweep(azimuth_count=24))[0])
    bad[500:502] = b"\x00\x00"   # block 5's flag
    with pytest.raises(vlp16.PacketError, match="0xFFEE"):
        vlp16.decode_packet(bytes(bad))
    with pytest.raises(vlp16.PacketError, match="0xFFEE"):
        vlp16.check_packet(bytes(bad))


def test_receiver_assembles_sweeps_from_udp_and_ignores_junk():
    receiver = Vlp16Receiver(0)
    try:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        sweep_a, sweep_b = grid_sweep(1), grid_sweep(2)
        sock.sendto(b"junk", ("127.0.0.1", receiver.port))
        for packet in vlp16.encode_sweep(sweep_a) + vlp16.encode_sweep(sweep_b):
            sock.sendto(packet, ("127.0.0.1", receiver.port))
        deadline = time.time() + 3
        while receiver.sweeps < 2 and time.time() < deadline:
            time.sleep(0.01)
        assert receiver.sweeps == 2 and receiver.bad_packets == 1
        points, when, _ = receiver.latest()
        assert abs(when - time.time()) < 3
        dist, _ = nearest(points, sweep_b)
        assert np.all(dist <= bound(sweep_b))
        sock.close()
    finally:
        receiver.close()


def test_emulator_streams_the_simulators_points():
    """Real SimBackend in a world with a tree ahead -> emulator -> UDP -> decode == the sweep the simulator made
    (moved into the sensor frame), within the format's resolution; intensities are integers of the simulator's."""
    from spot_vapor.config import load_config
    from spot_vapor.driver.sim_backend import SimBackend
    from spot_vapor.emulator.server import EmulatorOptions, EmulatorServer
    from spot_vapor.sim.world import load_world, resolve_world

    config = load_config()
    receiver = Vlp16Receiver(0)
    sim = SimBackend(load_world(resolve_world("test-tree-ahead")), config.sim, seed=1)
    mount = config.sim.lidar.mount_z_m
    server = EmulatorServer(sim, EmulatorOptions(port=0, velodyne_port=receiver.port, lidar_mount_z_m=mount))
    try:
        server.start()
        deadline = time.time() + 20
        while receiver.sweeps < 1 and time.time() < deadline:
            time.sleep(0.02)
        assert receiver.sweeps >= 1, "no VLP-16 sweep arrived from the emulator"
        with server.robot.lock:
            server.robot.scan_frozen = True       # no newer sweep: what arrived last is what was sent last
        time.sleep(0.3)
        sent = server._sender.last_sent
        points, _, step = receiver.latest()
    finally:
        server.stop()
        receiver.close()
    expected = sent.points.astype(np.float64).copy()
    expected[:, 2] -= mount
    assert len(points) == len(expected) > 1000
    # the simulator's 900 azimuths come through as its 0.4 deg step: perception then leaves the sums as they are
    assert step == 360.0 / config.sim.lidar.azimuth_count
    dist, idx = nearest(points, expected)
    rng = np.linalg.norm(expected[:, :3], axis=1)
    # The simulator casts rays at exactly the VLP-16 laser angles from the sensor centre: quantisation and the real
    # sensor's beam-origin offsets (<= 11.2 mm) are all that separate the two.
    assert np.all(dist <= bound(expected) + 1e-4)
    assert np.all(np.abs(points[idx, 3] - np.round(expected[:, 3])) <= 0.5)
    # The tree is seen: returns much closer than the open ground's far ring.
    assert (rng < 5).sum() > 50


def real_like_packets(count=8, step=40, seed=0):
    """Packets as a VLP-16 spinning uniformly sends them: block azimuths ``step`` hundredths apart, both firing
    sequences filled, random ranges and reflectivities."""
    rng = np.random.default_rng(seed)
    packets = np.zeros(count, dtype=vlp16._PACKET)
    blocks = packets["blocks"]
    blocks["flag"] = vlp16.BLOCK_FLAG
    blocks["azimuth"] = (1000 + step * np.arange(count * 12)).reshape(count, 12) % 36000
    blocks["channels"]["distance"] = rng.integers(500, 30000, (count, 12, 32))
    blocks["channels"]["reflectivity"] = rng.integers(0, 256, (count, 12, 32))
    packets["return_mode"], packets["product_id"] = vlp16.RETURN_MODE_STRONGEST, vlp16.PRODUCT_ID_VLP16
    raw = packets.tobytes()
    return [raw[k * vlp16.PACKET_SIZE:(k + 1) * vlp16.PACKET_SIZE] for k in range(count)]


def test_the_azimuth_step_is_read_from_the_stream_whatever_the_encoding():
    """A spinning VLP-16 at 10 Hz (blocks 0.4 deg apart, two firing sequences each: 0.2 deg a firing), and the
    emulator's encoding of 900- and 1800-azimuth sweeps (one column per block, a filler block after it), some
    columns without any return (sky)."""
    assert vlp16.azimuth_step_deg(real_like_packets(count=150, step=40)) == pytest.approx(0.2)
    assert vlp16.azimuth_step_deg(real_like_packets(count=150, step=20)) == pytest.approx(0.1)
    for count in (900, 1800):
        sweep = grid_sweep(3, azimuth_count=count)
        sweep = sweep[np.random.default_rng(0).random(len(sweep)) < 0.5]          # misses everywhere
        assert vlp16.azimuth_step_deg(vlp16.encode_sweep(sweep)) == pytest.approx(360.0 / count)
    assert vlp16.azimuth_step_deg([]) is None


def test_an_independent_decoder_reads_real_sensor_packets_like_we_do():
    """velodyne-decoder (an independent C++ implementation, when installed) and ours agree on packets like a
    spinning VLP-16 sends: precise per-laser azimuth, elevations and vertical corrections included. (It rounds
    azimuths to 0.01 deg: that is the tolerance.)"""
    vd = pytest.importorskip("velodyne_decoder")
    packets = real_like_packets()
    decoder = vd.ScanDecoder(vd.Config(model=vd.Model.VLP16))
    block_s = 12 * vlp16.BLOCK_TIME_US * 1e-6
    vector = vd.PacketVector([vd.VelodynePacket(k * block_s, np.frombuffer(p, np.uint8)) for k, p in enumerate(packets)])
    _, theirs = decoder.decode(vector)
    ours = vlp16.decode_packets(packets)
    assert len(theirs) == len(ours) == 8 * 12 * 32
    dist, idx = nearest(ours, theirs[:, :4].astype(np.float64))
    r = np.linalg.norm(theirs[:, :3], axis=1)
    assert np.all(dist <= r * math.radians(0.0051) + 1e-4), dist.max()
    assert np.array_equal(ours[idx, 3], theirs[:, 3])


def dual_return_packets(count=8, step=40, seed=0):
    """Packets as a VLP-16 in dual-return mode sends them: block pairs at one azimuth, ``step`` hundredths from
    pair to pair, the first block of a pair holding the last return, the second the strongest (the second strongest
    when the last was the strongest), both the same where there was one return. Also returns, for each pair, the
    channels' stronger return (distance, reflectivity), (count, 6, 32) each."""
    rng = np.random.default_rng(seed)
    shape = (count, 6, 32)
    last, other = rng.integers(500, 30000, shape), rng.integers(500, 30000, shape)
    last_refl, other_refl = rng.integers(0, 256, shape), rng.integers(0, 256, shape)
    one_return = rng.random(shape) < 0.3
    other[one_return], other_refl[one_return] = last[one_return], last_refl[one_return]
    last[:, :, 5] = other[:, :, 5] = 0                                   # a laser that saw nothing (sky)
    packets = np.zeros(count, dtype=vlp16._PACKET)
    blocks = packets["blocks"]
    blocks["flag"] = vlp16.BLOCK_FLAG
    blocks["azimuth"] = np.repeat((1000 + step * np.arange(count * 6)) % 36000, 2).reshape(count, 12)
    blocks["channels"]["distance"] = np.stack([last, other], axis=2).reshape(count, 12, 32)
    blocks["channels"]["reflectivity"] = np.stack([last_refl, other_refl], axis=2).reshape(count, 12, 32)
    packets["return_mode"], packets["product_id"] = vlp16.RETURN_MODE_DUAL, vlp16.PRODUCT_ID_VLP16
    raw = packets.tobytes()
    stronger = other_refl >= last_refl
    strongest = (np.where(stronger, other, last), np.where(stronger, other_refl, last_refl))
    return [raw[k * vlp16.PACKET_SIZE:(k + 1) * vlp16.PACKET_SIZE] for k in range(count)], strongest


def test_dual_return_packets_decode_to_the_strongest_return_of_each_firing():
    """A sensor left in dual-return mode must not double the intensity sums of eq. 4: each firing decodes to its
    strongest return, the points a strongest-mode sensor would have sent for the same firings, in the same order;
    the firing step is read as in strongest mode."""
    dual, (distance, reflectivity) = dual_return_packets(count=8, step=40)
    single = np.zeros(4, dtype=vlp16._PACKET)          # the same 48 firings, 12 to a packet, strongest mode
    blocks = single["blocks"]
    blocks["flag"] = vlp16.BLOCK_FLAG
    blocks["azimuth"] = ((1000 + 40 * np.arange(48)) % 36000).reshape(4, 12)
    blocks["channels"]["distance"] = distance.reshape(4, 12, 32)
    blocks["channels"]["reflectivity"] = reflectivity.reshape(4, 12, 32)
    single["return_mode"], single["product_id"] = vlp16.RETURN_MODE_STRONGEST, vlp16.PRODUCT_ID_VLP16
    raw = single.tobytes()
    expected = vlp16.decode_packets([raw[k * vlp16.PACKET_SIZE:(k + 1) * vlp16.PACKET_SIZE] for k in range(4)])
    decoded = vlp16.decode_packets(dual)
    assert len(decoded) == 8 * 6 * 31                       # one point per firing that returned, not two
    np.testing.assert_allclose(decoded, expected, atol=1e-5)
    assert vlp16.azimuth_step_deg(dual) == pytest.approx(0.2)
    # Around a mode change a sweep holds both kinds: each packet decodes by its own mode.
    strongest_mode = [raw[k * vlp16.PACKET_SIZE:(k + 1) * vlp16.PACKET_SIZE] for k in range(4)]
    np.testing.assert_allclose(vlp16.decode_packets(strongest_mode[:2] + dual[4:]),
                               np.concatenate([expected[:2 * 12 * 31], decoded[4 * 6 * 31:]]), atol=1e-5)


def test_an_independent_decoder_places_dual_return_points_where_we_do():
    """velodyne-decoder keeps both returns of a dual-return stream; ours keeps the stronger of each firing, which
    must be one of its points (position within its 0.01 deg azimuth rounding, same intensity)."""
    vd = pytest.importorskip("velodyne_decoder")
    packets, _ = dual_return_packets()
    decoder = vd.ScanDecoder(vd.Config(model=vd.Model.VLP16))
    block_s = 12 * vlp16.BLOCK_TIME_US * 1e-6
    vector = vd.PacketVector([vd.VelodynePacket(k * block_s, np.frombuffer(p, np.uint8)) for k, p in enumerate(packets)])
    _, theirs = decoder.decode(vector)
    ours = vlp16.decode_packets(packets)
    assert len(theirs) > len(ours) == 8 * 6 * 31
    dist, idx = nearest(theirs[:, :4].astype(np.float64), ours)
    r = np.linalg.norm(ours[:, :3], axis=1)
    assert np.all(dist <= r * math.radians(0.0051) + 1e-4), dist.max()
    assert np.array_equal(theirs[idx, 3], ours[:, 3])


def test_packets_of_another_mode_or_model_are_refused_with_the_reason_and_the_receiver_logs_it(caplog):
    good = vlp16.encode_sweep(grid_sweep(azimuth_count=24))[0]
    unknown_mode, hi_res = bytearray(good), bytearray(good)
    unknown_mode[1204] = 0x3B
    hi_res[1205] = 0x24
    with pytest.raises(vlp16.PacketError, match="0x3b is none of the VLP-16's"):
        vlp16.decode_packets([bytes(unknown_mode)])
    with pytest.raises(vlp16.PacketError, match="0x24 is a Puck Hi-Res"):
        vlp16.check_packet(bytes(hi_res))
    receiver = Vlp16Receiver(0)
    try:
        sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        with caplog.at_level("WARNING", logger="spot_vapor.driver.vlp16_receiver"):
            for _ in range(3):
                sock.sendto(bytes(hi_res), ("127.0.0.1", receiver.port))
            deadline = time.time() + 3
            while receiver.bad_packets < 3 and time.time() < deadline:
                time.sleep(0.01)
        sock.close()
        assert receiver.bad_packets == 3 and receiver.sweeps == 0
        warnings = [r.getMessage() for r in caplog.records if "Puck Hi-Res" in r.getMessage()]
        assert len(warnings) == 1, warnings             # once per reason, not once per datagram
    finally:
        receiver.close()
