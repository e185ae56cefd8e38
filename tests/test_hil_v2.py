"""The HIL server (protocol v2) seen from a client: sessions, bad datagrams, duplicates, free-running time."""

import socket
import time

import numpy as np
import pytest

from ehatrack.errors import EhatrackError
from ehatrack.model.discrete import paper_model
from ehatrack.realtime.hil import PlantServer
from ehatrack.realtime.loop import BAD_VALUE, BUSY, CLOSE, OK, OPEN, READ, REPLY, RESET, WRITE, decode, encode
from ehatrack.runtime.linear_plant import LinearPlant
from ehatrack.twin import TwinPlant


class Client:
    """A raw protocol v2 client on loopback."""

    def __init__(self, port):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.settimeout(1.0)
        self.addr = ("127.0.0.1", port)
        self.session = 0

    def send(self, data: bytes):
        self.sock.sendto(data, self.addr)

    def ask(self, kind, seq=0, value=0.0, session=None):
        self.send(encode(kind, self.session if session is None else session, seq, value))
        while True:
            msg = decode(self.sock.recvfrom(64)[0])
            if msg and msg[0] == kind | REPLY and msg[3] == seq:
                return msg

    def close(self):
        self.sock.close()


@pytest.fixture
def twin_server():
    with PlantServer(TwinPlant(seed=3)) as server:
        yield server


def test_one_owner_and_bad_input_never_stops_the_server(twin_server):
    a, b = Client(twin_server.port), Client(twin_server.port)
    try:
        assert a.ask(OPEN, value=1e9)[2] == BAD_VALUE  # resets are checked against the stroke
        assert a.ask(OPEN, value=-5.0)[2] == BAD_VALUE
        msg = a.ask(OPEN, value=50.0)
        assert msg[2] == OK and abs(msg[5] - 50.0) < 0.5
        a.session = msg[1]
        assert b.ask(OPEN, value=50.0)[2] == BUSY  # a second client is refused, and told so
        # the datagram that killed the old server, garbage, a NaN reset: counted, dropped
        a.send(encode(RESET, a.session, 2**64 - 1, float("nan")))
        a.send(b"\x00" * 16)
        a.send(b"EHA2" + b"\x00" * 44)
        a.send(encode(WRITE, a.session, 1, float("inf")))
        assert a.ask(RESET, value=1e9)[2] == BAD_VALUE
        assert a.ask(READ, seq=1)[2] == OK  # still serving
        assert a.ask(CLOSE)[2] == OK
        b.session = b.ask(OPEN, value=60.0)[1]  # released: the next client may take it
        assert b.session != a.session
    finally:
        a.close()
        b.close()
    s = twin_server.stats
    assert s["malformed"] == 4 and s["refused"] >= 4 and s["sessions"] == 2


def test_free_running_plant_has_its_own_clock_and_holds_the_command(twin_server):
    c = Client(twin_server.port)
    try:
        c.session = c.ask(OPEN, value=50.0)[1]
        c.send(encode(WRITE, c.session, 1, 2.0))  # 2 V extends at ~130 mm/s
        c.send(encode(WRITE, c.session, 1, -9.0))  # a duplicate seq: dropped, never applied
        c.send(encode(WRITE, c.session, 0, -9.0))  # an older one: dropped
        t0 = time.monotonic()
        first = c.ask(READ, seq=2)
        time.sleep(0.3)  # nobody asks: the plant keeps moving on the held command
        later = c.ask(READ, seq=3)
        dt = time.monotonic() - t0
    finally:
        c.close()
    assert later[4] > first[4]  # plant samples advanced without any request
    assert later[6] == pytest.approx(later[4] * 0.005)  # replies carry the plant's time stamp
    assert later[6] - first[6] == pytest.approx(dt, abs=0.15)
    assert later[5] > first[5] + 10.0  # moving up, so the 2 V command (not -9 V) is held
    assert twin_server.command == 2.0
    assert twin_server.stats["duplicates"] == 2


def test_lockstep_duplicates_never_step_twice():
    with PlantServer(LinearPlant(paper_model(), noise_std=0.0, seed=1), lockstep=True) as server:
        c = Client(server.port)
        try:
            c.session = c.ask(OPEN, value=40.0)[1]
            for seq in (1, 1, 1, 2, 2):
                c.send(encode(WRITE, c.session, seq, 1.0))
            msg = c.ask(READ, seq=3)
        finally:
            c.close()
        assert msg[4] == 2 and server.stats["duplicates"] == 3


def test_server_settings_are_checked():
    with pytest.raises(EhatrackError, match=r"0\.\.65535"):
        PlantServer(TwinPlant(), port=70000)
    with pytest.raises(EhatrackError, match="divide"):
        PlantServer(TwinPlant(), substep=0.003)
    with PlantServer(TwinPlant()) as server, pytest.raises(EhatrackError, match="cannot listen"):
        PlantServer(TwinPlant(), port=server.port)
    assert np.isfinite(server.samples)
