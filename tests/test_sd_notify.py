"""sd_notify: datagrams to $NOTIFY_SOCKET as systemd reads them, a no-op without it."""

from __future__ import annotations

import socket

import pytest

from packtherm.service.onboard.sd_notify import Notifier, watchdog_interval_s


@pytest.fixture()
def fake_systemd(tmp_path):
    path = tmp_path / "notify"
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind(str(path))
    sock.settimeout(2.0)
    yield str(path), sock
    sock.close()


def test_ready_watchdog_and_status_arrive_as_systemd_reads_them(fake_systemd):
    path, sock = fake_systemd
    n = Notifier(path)
    assert n.ready("first tick done") and n.watchdog() and n.stopping()
    got = [sock.recv(4096).decode() for _ in range(3)]
    assert got == ["READY=1\nSTATUS=first tick done", "WATCHDOG=1", "STOPPING=1"]
    assert n.sent == 3 and n.failed == 0


def test_without_systemd_it_does_nothing(monkeypatch):
    monkeypatch.delenv("NOTIFY_SOCKET", raising=False)
    n = Notifier()
    assert not n.enabled and not n.watchdog() and n.sent == 0


def test_a_vanished_socket_is_counted_not_raised(tmp_path):
    n = Notifier(str(tmp_path / "gone"))
    assert not n.watchdog() and n.failed == 1


def test_abstract_namespace_socket():
    sock = socket.socket(socket.AF_UNIX, socket.SOCK_DGRAM)
    sock.bind("\0packtherm-test-notify")
    sock.settimeout(2.0)
    try:
        assert Notifier("@packtherm-test-notify").watchdog()
        assert sock.recv(100) == b"WATCHDOG=1"
    finally:
        sock.close()


def test_watchdog_interval_is_half_the_timeout(monkeypatch):
    monkeypatch.setenv("WATCHDOG_USEC", "10000000")
    monkeypatch.delenv("WATCHDOG_PID", raising=False)
    assert watchdog_interval_s() == 5.0
    monkeypatch.setenv("WATCHDOG_PID", "1")  # meant for another process
    assert watchdog_interval_s() is None
