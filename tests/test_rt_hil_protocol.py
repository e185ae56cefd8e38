"""The HIL server (protocol v3) seen from a client: sessions and their tokens, bad and forged datagrams,
the seq window, the shared key, the server's own watchdog, duplicates, free-running time.

Raw protocol clients on loopback; a spoofer with a raw socket where the machine permits one
(root or CAP_NET_RAW), bounded in count and time.  Behaviour only, never latency.
"""

import hashlib
import hmac
import os
import random
import socket
import struct
import time

import numpy as np
import pytest

from ehatrack.errors import EhatrackError
from ehatrack.model.discrete import paper_model
from ehatrack.realtime import rtlib
from ehatrack.realtime.hil import PlantServer
from ehatrack.realtime.loop import (
    BAD_SEQ,
    BAD_VALUE,
    BUSY,
    CLOSE,
    EXPIRED,
    NO_SESSION,
    OK,
    OPEN,
    READ,
    REPLY,
    RESET,
    SAFE,
    SIZE,
    WRITE,
    decode,
    encode,
)
from ehatrack.runtime.linear_plant import LinearPlant
from ehatrack.twin import TwinPlant


class Client:
    """A raw protocol v3 client on loopback."""

    def __init__(self, port, key=b"", timeout=1.0):
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.settimeout(timeout)
        self.addr = ("127.0.0.1", port)
        self.session = 0
        self.key = key

    def send(self, data: bytes):
        self.sock.sendto(data, self.addr)

    def ask(self, kind, seq=0, value=0.0, session=None):
        """The reply to one request, or None when none comes within the timeout."""
        self.send(encode(kind, self.session if session is None else session, seq, value, key=self.key))
        while True:
            try:
                msg = decode(self.sock.recvfrom(128)[0], self.key)
            except TimeoutError:
                return None
            if msg and msg[0] == kind | REPLY and msg[3] == seq:
                return msg

    def open(self, y0=50.0):
        msg = self.ask(OPEN, seq=random.getrandbits(64), value=y0)
        assert msg is not None and msg[2] == OK, msg
        self.session = msg[1]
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
        msg = a.open(50.0)
        assert abs(msg[5] - 50.0) < 0.5 and msg[1] != 0  # a random 64-bit token
        assert b.ask(OPEN, value=50.0)[2] == BUSY  # a second client is refused, and told so
        # the datagram that killed the v2 server, garbage, a v2 datagram, a NaN reset: counted, dropped
        a.send(encode(RESET, a.session, 2**64 - 1, float("nan")))
        a.send(b"\x00" * 16)
        a.send(b"EHA2" + b"\x00" * 44)
        a.send(encode(WRITE, a.session, 1, float("inf")))
        assert a.ask(RESET, seq=1, value=1e9)[2] == BAD_VALUE
        assert a.ask(READ, seq=1)[2] == OK  # still serving
        assert a.ask(CLOSE, seq=2)[2] == OK
        b.open(60.0)  # released: the next client may take it
        assert b.session != a.session
    finally:
        a.close()
        b.close()
    s = twin_server.stats
    assert s["malformed"] == 4 and s["refused"] >= 4 and s["sessions"] == 2


def test_free_running_plant_has_its_own_clock_and_holds_the_command(twin_server):
    c = Client(twin_server.port)
    try:
        c.open(50.0)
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
            c.open(40.0)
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


# --- protocol v3: tokens, forgery, the seq window, the key, the server's own watchdog -----------------


def test_hmac_and_sha256_are_pythons():
    so = rtlib.lib()
    rng = random.Random(17)
    out = ctypes_buffer = bytes(32)
    for n_key in (0, 1, 16, 63, 64, 65, 131, 256):
        for n_msg in (0, 1, 55, 56, 63, 64, 65, 88, 1000):
            key, msg = rng.randbytes(n_key), rng.randbytes(n_msg)
            buf = __import__("ctypes").create_string_buffer(32)
            so.eha_hmac_sha256(key, len(key), msg, len(msg), buf)
            assert buf.raw == hmac.new(key, msg, hashlib.sha256).digest(), (n_key, n_msg)
            so.eha_sha256(msg, len(msg), buf)
            assert buf.raw == hashlib.sha256(msg).digest()
    assert out == ctypes_buffer  # untouched: the C side wrote into its own buffers


def test_tokens_are_random_not_counted(twin_server):
    tokens = []
    for _ in range(12):
        c = Client(twin_server.port)
        try:
            tokens.append(c.open()[1])
            assert c.ask(CLOSE, seq=1)[2] == OK
        finally:
            c.close()
    assert len(set(tokens)) == len(tokens) and 0 not in tokens
    assert max(tokens) > 2**56 and sorted(tokens) != tokens  # not 1, 2, 3 ... as in v2


def _twin_sockets(port):
    """Two sockets sending from one address and port: the owner and a forger (SO_REUSEPORT)."""
    socks = []
    for _ in range(2):
        s = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        s.setsockopt(socket.SOL_SOCKET, socket.SO_REUSEPORT, 1)
        s.settimeout(0.3)
        socks.append(s)
    socks[0].bind(("127.0.0.1", 0))
    socks[1].bind(socks[0].getsockname())
    socks[0].connect(("127.0.0.1", port))  # the replies to that address and port come to the owner
    owner, forger = Client(port, timeout=0.3), Client(port, timeout=0.3)
    owner.sock.close(), forger.sock.close()
    owner.sock, forger.sock = socks
    return owner, forger


def test_a_forger_on_the_owners_port_cannot_write_close_reset_or_reopen(twin_server):
    owner, forger = _twin_sockets(twin_server.port)
    try:
        owner.open(40.0)
        owner.send(encode(WRITE, owner.session, 1, 0.5))
        # the forged datagrams of the issue: guessed tokens (v2's ids were 1, 2, 3 ...), seq 2^63 at 10 V,
        # CLOSE, RESET to 290 mm, a fresh OPEN
        for guess in [*range(1, 50), *(random.getrandbits(64) for _ in range(50))]:
            forger.send(encode(WRITE, guess, 2**63, 10.0))
            forger.send(encode(CLOSE, guess, 2))
            forger.send(encode(RESET, guess, 3, 290.0))
            time.sleep(0.001)  # paced: a full socket buffer would drop them unseen
        forger.send(encode(OPEN, 0, 99, 290.0))
        assert forger.ask(READ, seq=5, session=owner.session + 1) is None  # never answered
        time.sleep(0.05)
        assert twin_server.command == 0.5  # the owner's command holds
        owner.send(encode(WRITE, owner.session, 2, 0.25))  # and its next one applies
        msg = owner.ask(READ, seq=6)
        assert msg[2] == OK and msg[5] < 60.0  # not reset to 290 mm
        time.sleep(0.05)
        assert twin_server.command == 0.25
    finally:
        owner.close()
        forger.close()
    s = twin_server.stats
    # every one the server received was counted as forged (a loaded machine may drop some unseen)
    assert 0 < s["forged"] <= 3 * 99 + 2 and s["requests"] - s["forged"] <= 6
    assert s["sessions"] == 1 and s["resets"] == 1


def test_the_seq_window_refuses_a_jump(twin_server):
    c = Client(twin_server.port)
    try:
        c.open(40.0)
        c.send(encode(WRITE, c.session, 2**63, 10.0))  # the owner's own jump: refused
        c.send(encode(WRITE, c.session, 1, 0.5))
        assert c.ask(SAFE, seq=2**40, value=0.0)[2] == BAD_SEQ
        time.sleep(0.05)
        assert twin_server.command == 0.5
        assert c.ask(SAFE, seq=2, value=0.0)[2:6:3] == (OK, 0.0)  # acknowledged with the command held
        assert c.ask(SAFE, seq=2, value=0.0)[2] == BAD_SEQ  # once only
    finally:
        c.close()
    assert twin_server.stats["bad_seq"] == 2 and twin_server.stats["safe_acks"] == 1


def test_with_a_shared_key_only_keyed_datagrams_count():
    key = os.urandom(32)
    with PlantServer(TwinPlant(seed=3), key=key) as server:
        plain, wrong, good = (
            Client(server.port, timeout=0.3),
            Client(server.port, b"x" * 32, 0.3),
            Client(server.port, key),
        )
        try:
            assert plain.ask(OPEN, seq=1, value=50.0) is None and wrong.ask(OPEN, seq=2, value=50.0) is None
            good.open(50.0)
            # the token is no secret to a peer that reads the traffic; without the key it is worth nothing
            plain.send(encode(WRITE, good.session, 1, 10.0))
            wrong.send(encode(WRITE, good.session, 1, 10.0, key=b"x" * 32))
            assert good.ask(READ, seq=1)[2] == OK
            time.sleep(0.05)
            assert server.command == 0.0
        finally:
            for c in (plain, wrong, good):
                c.close()
        assert server.stats["unauthenticated"] == 4 and server.stats["sessions"] == 1


def test_a_silent_owner_gets_the_safe_command_not_its_last():
    with PlantServer(TwinPlant(seed=3), owner_timeout=0.3, safe_command=0.0) as server:
        c = Client(server.port)
        try:
            c.open(150.0)
            c.send(encode(WRITE, c.session, 1, -1.64))  # the command, driving to the end stop
            time.sleep(0.05)
            assert server.command == -1.64
            t_end = time.monotonic() + 5.0
            while server.stats["owner_timeouts"] == 0 and time.monotonic() < t_end:
                time.sleep(0.02)
            assert server.stats["owner_timeouts"] == 1 and server.command == 0.0
            # the stalled owner comes back: told its session expired and what the valve holds
            msg = c.ask(SAFE, seq=2, value=0.0)
            assert msg[2] == EXPIRED and msg[5] == 0.0 and msg[1] == c.session
            assert c.ask(READ, seq=3, session=c.session ^ 1)[2] == NO_SESSION
        finally:
            c.close()


def test_a_flood_of_random_and_mutated_datagrams_never_stops_the_server(twin_server):
    rng = random.Random(5)
    owner, junk = Client(twin_server.port), Client(twin_server.port, timeout=0.3)
    try:
        owner.open(60.0)
        valid = encode(WRITE, owner.session, 1, 0.5)
        t_end = time.monotonic() + 10.0
        t_alive = time.monotonic() + 0.2
        sent = 0
        while sent < 40_000 and time.monotonic() < t_end:  # bounded in count and time
            kind = rng.random()
            if kind < 0.3:
                data = rng.randbytes(rng.choice([0, 1, 47, 48, 87, 88, 89, 200]))
            elif kind < 0.8:
                b = bytearray(valid)
                for _ in range(rng.randint(1, 4)):
                    b[rng.randrange(SIZE)] = rng.randrange(256)
                data = bytes(b)
            else:
                data = encode(
                    rng.randrange(1, 7) | rng.choice([0, REPLY]), rng.getrandbits(64), rng.getrandbits(64),
                    rng.choice([float("nan"), float("inf"), 1e300, -5.0, 150.0]),
                )  # fmt: skip
            # from the owner's address only what lacks its token (a mutated datagram of its own that
            # kept the token is the owner speaking: without a key nothing can tell them apart)
            mine = len(data) == SIZE and data[8:16] == valid[8:16]
            (junk if mine or rng.random() < 0.5 else owner).send(data)
            sent += 1
            if time.monotonic() > t_alive:  # the owner speaks now and then: never silent past its timeout
                owner.send(encode(READ, owner.session, sent))
                t_alive = time.monotonic() + 0.2
        time.sleep(0.2)
        # still serving, still the owner's (a read or two may be lost to the flood's full buffer)
        replies = [owner.ask(READ, seq=k) for k in range(1, 4)]
        assert any(r is not None and r[2] == OK for r in replies), replies
    finally:
        owner.close()
        junk.close()
    s = twin_server.stats
    assert s["requests"] >= sent // 2 and s["sessions"] == 1


def _struct_ok():
    assert struct.calcsize("<4sHHQIIQQdd") + 32 == SIZE == 88
