"""Velodyne captures: a VLP-16 pcap written packet by packet to the manual's layout, decoded by
velodyne-decoder through --dataloader velodyne: every laser at its elevation and distance."""

from __future__ import annotations

import numpy as np
import pytest

from panomap.errors import DataError
from panomap.io import open_dataset
from panomap.io.velodyne import (
    VLP16_ELEVATION_DEG,
    VelodyneCapture,
    azimuth_share,
    write_vlp16_capture,
)


def test_vlp16_rotations_read_back(tmp_path):
    distances = 4.0 + 0.5 * np.arange(16)
    pcap = write_vlp16_capture(tmp_path / "drive.pcap", distances, rotations=3)
    with pytest.raises(DataError, match="holds no poses; map it with --odometry kiss-icp"):
        open_dataset(pcap)
    scans = open_dataset(pcap, require_poses=False)
    assert type(scans).name == "velodyne" and scans.model == "VLP16" and len(scans) >= 2
    np.testing.assert_allclose(np.diff(scans.times), 0.1, atol=2e-3)
    s = scans[1]
    rng = np.linalg.norm(s.points, axis=1)
    elev = np.degrees(np.arcsin(s.points[:, 2] / rng))
    laser = {e: k for k, e in enumerate(VLP16_ELEVATION_DEG)}
    want = distances[[laser[int(round(e))] for e in elev]]
    # The decoder adds no lever arm for the VLP-16: ranges come back to the 2 mm unit.
    np.testing.assert_allclose(rng, want, atol=0.004)
    assert set(np.round(elev).astype(int)) == set(VLP16_ELEVATION_DEG)
    assert len(s) > 16 * 800 and np.all(s.remission == 100)
    assert len(scans[0]) > 0  # going back starts a new pass


def test_a_capture_stopping_mid_turn_drops_its_last_rotation(tmp_path):
    """Two and a half rotations: the half is partial by azimuth coverage, dropped and counted
    at the default share, kept with keep_partial_frames."""
    pcap = write_vlp16_capture(tmp_path / "half.pcap", np.full(16, 5.0), rotations=2.5)
    scans = open_dataset(pcap, require_poses=False, min_frame_rotation_share=0.8)
    assert len(scans) == 2 and scans.dropped_frames == 1
    kept = open_dataset(pcap, require_poses=False, min_frame_rotation_share=0.8,
                        keep_partial_frames=True)
    assert len(kept) == 3 and kept.dropped_frames == 0
    assert 0.4 < azimuth_share(kept[2].points) < 0.6
    assert [len(scans[i]) for i in range(2)] == [len(kept[i]) for i in range(2)]


def test_info_counts_the_dropped_rotation(tmp_path, capsys, monkeypatch):
    from helpers import cli

    pcap = write_vlp16_capture(tmp_path / "half.pcap", np.full(16, 5.0), rotations=2.5)
    monkeypatch.setenv("COLUMNS", "250")  # one table row a line
    cli("info", pcap)
    out = " ".join(capsys.readouterr().out.split())
    assert "│ sensor │ Velodyne VLP16 │" in out and "│ scans │ 2 │" in out
    assert "│ partial frames dropped │ 1 (each covering less than 80% of a rotation" in out


def test_an_ouster_json_beside_a_velodyne_pcap_is_no_evidence(tmp_path):
    """The format is told from the pcap's packets, whatever JSON sits in its folder."""
    pcap = write_vlp16_capture(tmp_path / "drive.pcap", np.full(16, 5.0), rotations=2)
    (tmp_path / "sensor.json").write_text('{"beam_altitude_angles": [], "lidar_mode": "x"}')
    assert type(open_dataset(pcap, require_poses=False)).name == "velodyne"


def test_not_a_pcap(tmp_path):
    bad = tmp_path / "bad.pcap"
    bad.write_bytes(b"not a capture at all")
    with pytest.raises(DataError, match="is not a readable pcap file"):
        VelodyneCapture(bad, require_poses=False)


def test_an_unknown_product_id_is_one_sentence(tmp_path):
    """A product byte velodyne-decoder has no model for, constant (so no HDL-64E status
    stream): refused, naming the ids it knows."""
    import dpkt

    pcap = write_vlp16_capture(tmp_path / "drive.pcap", np.full(16, 5.0), rotations=1)
    odd = tmp_path / "odd.pcap"
    with open(pcap, "rb") as f, open(odd, "wb") as g:
        writer = dpkt.pcap.Writer(g)
        for ts, buf in dpkt.pcap.Reader(f):
            writer.writepkt(buf[:-1] + b"\x99", ts=ts)  # the UDP payload ends the frame
    with pytest.raises(DataError, match=r"product id 0x99 is not one of 0x21 HDL32E, .*and the "
                       "packets are no HDL-64E's"):
        VelodyneCapture(odd, require_poses=False)


def test_vli16_packets_are_refused_by_name(tmp_path):
    """1212-byte packets are told apart from the 1206-byte ones velodyne-decoder reads."""
    import socket

    import dpkt

    path = tmp_path / "vli16.pcap"
    with open(path, "wb") as f:
        writer = dpkt.pcap.Writer(f)
        for i in range(10):
            udp = dpkt.udp.UDP(sport=2368, dport=2368, data=bytes(1212))
            udp.ulen = len(udp)
            ip = dpkt.ip.IP(src=socket.inet_aton("192.168.1.201"),
                            dst=socket.inet_aton("192.168.1.100"), p=dpkt.ip.IP_PROTO_UDP, data=udp)
            ip.len = len(ip)
            eth = dpkt.ethernet.Ethernet(type=dpkt.ethernet.ETH_TYPE_IP, data=ip)
            writer.writepkt(bytes(eth), ts=1.0 + i * 1e-3)
    with pytest.raises(DataError, match="holds 1212-byte Velodyne packets \\(a VLI-16's\\)"):
        open_dataset(path, require_poses=False)


def test_a_pcapng_capture_reads_as_its_pcap(tmp_path):
    """Wireshark writes pcapng: the same packets read as the same rotations."""
    import dpkt

    pcap = write_vlp16_capture(tmp_path / "drive.pcap", np.full(16, 5.0), rotations=2)
    ng = tmp_path / "drive.pcapng"
    with open(pcap, "rb") as f, open(ng, "wb") as g:
        writer = dpkt.pcapng.Writer(g)
        for ts, buf in dpkt.pcap.Reader(f):
            writer.writepkt(buf, ts=ts)
    a, b = (open_dataset(p, require_poses=False) for p in (pcap, ng))
    assert type(b).name == "velodyne" and len(a) == len(b) >= 2
    np.testing.assert_array_equal(a[1].points, b[1].points)
