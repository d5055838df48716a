"""TLS, user/password and access control with real Zenoh sessions and a CA made in the test."""

from __future__ import annotations

import json
import socket
import threading
from contextlib import contextmanager

import pytest
import zenoh

from bench.certs import make_ca
from runtime.security import (
    Credentials,
    Grant,
    SecurityError,
    TlsSettings,
    access_control_settings,
    check_files,
    credentials_settings,
    dictionary_settings,
    explain_connect_failure,
    robot_grants,
    tls_connect_settings,
    tls_listen_settings,
    write_dictionary,
)

pytestmark = pytest.mark.timeout(60)

CONNECT_TIMEOUT_MS = 1000


@pytest.fixture(scope="module")
def pki(tmp_path_factory):
    """A trusted CA with a broker certificate and client certificates, and a rogue CA."""
    root = tmp_path_factory.mktemp("pki")
    good, rogue = make_ca(root, "good-ca"), make_ca(root, "rogue-ca")
    return {
        "ca": good,
        "rogue_ca": rogue,
        "broker": good.issue("broker", server_names=("127.0.0.1",)),
        "agent_a": good.issue("agent-a", client=True),
        "agent_b": good.issue("agent-b", client=True),
        "rogue_agent": rogue.issue("agent-a", client=True),  # right name, wrong signer
    }


def free_port() -> int:
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        return probe.getsockname()[1]


def config(mode: str, endpoint: str, settings: dict) -> zenoh.Config:
    conf = zenoh.Config()
    conf.insert_json5("mode", json.dumps(mode))
    conf.insert_json5("scouting/multicast/enabled", "false")
    conf.insert_json5("scouting/delay", "0")
    if mode == "router":
        conf.insert_json5("listen/endpoints", json.dumps([endpoint]))
    else:
        conf.insert_json5("connect/endpoints", json.dumps([endpoint]))
        conf.insert_json5("connect/timeout_ms", str(CONNECT_TIMEOUT_MS))
    for key, value in settings.items():
        conf.insert_json5(key, json.dumps(value))
    return conf


@contextmanager
def session(mode: str, endpoint: str, settings: dict | None = None):
    opened = zenoh.open(config(mode, endpoint, settings or {}))
    try:
        yield opened
    finally:
        opened.close()


def refused(endpoint: str, settings: dict) -> str:
    """Assert a client cannot open a session; return Zenoh's error text."""
    with pytest.raises(zenoh.ZError) as caught:
        zenoh.open(config("client", endpoint, settings)).close()
    return str(caught.value)


def round_trip(router: zenoh.Session, client: zenoh.Session, key: str = "check/ping") -> None:
    """Client publishes, the router's own subscriber receives: the link carries data."""
    arrived = threading.Event()
    subscriber = router.declare_subscriber(key, lambda _sample: arrived.set())
    try:
        client.put(key, b"x")
        assert arrived.wait(10), "no sample crossed the link"
    finally:
        subscriber.undeclare()


# ---- pure builders ---------------------------------------------------------------------


def test_every_generated_key_is_a_real_zenoh_key(pki, tmp_path):
    """Zenoh rejects unknown config keys at insert time: a typo here would fail."""
    tls = TlsSettings(str(pki["ca"].certificate), str(pki["broker"].certificate),
                      str(pki["broker"].private_key), mutual=True)
    client_tls = TlsSettings(str(pki["ca"].certificate), str(pki["agent_a"].certificate),
                             str(pki["agent_a"].private_key), mutual=True)
    dictionary = write_dictionary(tmp_path / "users", [Credentials("agent-a", "pw")])
    grants = [Grant("a", usernames=("agent-a",), publish=("r/0/**",), subscribe=("b/0/**",),
                    liveliness=("alive/0",))]
    for settings in (tls_listen_settings(tls), tls_connect_settings(client_tls),
                     credentials_settings(Credentials("agent-a", "pw")),
                     dictionary_settings(str(dictionary)), access_control_settings(grants)):
        conf = zenoh.Config()
        for key, value in settings.items():
            conf.insert_json5(key, json.dumps(value))
    assert json.loads(conf.get_json("access_control/default_permission")) == "deny"


def test_missing_or_incomplete_files_are_named(pki, tmp_path):
    with pytest.raises(SecurityError, match="root CA file not found: /nope/ca.pem"):
        check_files(TlsSettings("/nope/ca.pem"))
    with pytest.raises(SecurityError, match="listening broker needs a certificate"):
        check_files(TlsSettings(str(pki["ca"].certificate)), listening=True)
    with pytest.raises(SecurityError, match="both a certificate and its private key"):
        check_files(TlsSettings(str(pki["ca"].certificate), str(pki["broker"].certificate)))
    with pytest.raises(SecurityError, match="client certificate"):
        check_files(TlsSettings(str(pki["ca"].certificate), mutual=True))
    bad = tmp_path / "users"
    bad.write_text("agent-a:pw\nno-colon-here\n")
    with pytest.raises(SecurityError, match="line 2: expected user:password"):
        check_files(dictionary_file=str(bad))
    check_files(TlsSettings(str(pki["ca"].certificate), str(pki["broker"].certificate),
                            str(pki["broker"].private_key)), listening=True)


def test_dictionary_file_is_private(tmp_path):
    path = write_dictionary(tmp_path / "users", [Credentials("a", "x"), Credentials("b", "y")])
    assert path.read_text() == "a:x\nb:y\n"
    assert path.stat().st_mode & 0o077 == 0
    with pytest.raises(SecurityError, match="without ':'"):
        write_dictionary(tmp_path / "bad", [Credentials("a:b", "x")])


def test_robot_grants_refuse_a_robot_given_twice():
    keys = dict(inbound=lambda r: [f"in/{r}"], outbound=lambda r: [f"out/{r}"])
    grants = robot_grants({"host-a": [0, 1, 2], "host-b": [3]}, **keys)
    assert grants[0].publish == ("in/0", "in/1", "in/2")
    assert grants[1].subscribe == ("out/3",) and grants[1].usernames == ("host-b",)
    with pytest.raises(SecurityError, match="robot 2 is granted to both 'host-a' and 'host-b'"):
        robot_grants({"host-a": [0, 1, 2], "host-b": [2, 3]}, **keys)
    with pytest.raises(SecurityError, match="no user name or certificate"):
        access_control_settings([Grant("nobody", publish=("x",))])


# ---- TLS with real sessions ------------------------------------------------------------


@pytest.fixture
def tls_broker(pki):
    """A router on a tls/ endpoint with the good CA's broker certificate (no client certs)."""
    endpoint = f"tls/127.0.0.1:{free_port()}"
    tls = TlsSettings(str(pki["ca"].certificate), str(pki["broker"].certificate),
                      str(pki["broker"].private_key))
    with session("router", endpoint, tls_listen_settings(tls)) as router:
        yield endpoint, router


def test_right_ca_connects_and_carries_data(pki, tls_broker):
    endpoint, router = tls_broker
    tls = TlsSettings(str(pki["ca"].certificate))
    with session("client", endpoint, tls_connect_settings(tls)) as client:
        round_trip(router, client)
        links = client.info.links()
        assert links and all(link.dst.startswith("tls/") for link in links)


def test_wrong_ca_is_refused_with_a_clear_reason(pki, tls_broker):
    endpoint, _router = tls_broker
    tls = TlsSettings(str(pki["rogue_ca"].certificate))
    assert "Unable to connect" in refused(endpoint, tls_connect_settings(tls))
    reason = explain_connect_failure(endpoint, tls=tls)
    assert "not trusted by the root CA" in reason and "rogue-ca" in reason, reason


def test_plain_tcp_to_the_tls_port_is_refused_with_a_clear_reason(tls_broker):
    endpoint, _router = tls_broker
    plain = endpoint.replace("tls/", "tcp/")
    refused(plain, {})
    reason = explain_connect_failure(plain)
    assert "speaks TLS on this port" in reason and endpoint in reason, reason


def test_tls_client_to_a_plain_tcp_port_is_refused_with_a_clear_reason(pki):
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    with session("router", endpoint):
        tls_endpoint = endpoint.replace("tcp/", "tls/")
        tls = TlsSettings(str(pki["ca"].certificate))
        refused(tls_endpoint, tls_connect_settings(tls))
        reason = explain_connect_failure(tls_endpoint, tls=tls)
    assert "does not speak TLS" in reason, reason


def test_a_certificate_for_another_address_is_refused(pki, tls_broker):
    # The broker's certificate names 127.0.0.1 only; dialling it as "localhost" must fail.
    endpoint, _router = tls_broker
    by_name = endpoint.replace("127.0.0.1", "localhost")
    tls = TlsSettings(str(pki["ca"].certificate))
    refused(by_name, tls_connect_settings(tls))
    reason = explain_connect_failure(by_name, tls=tls)
    assert "does not name localhost" in reason, reason


def test_nothing_listening_is_named(pki):
    endpoint = f"tls/127.0.0.1:{free_port()}"
    reason = explain_connect_failure(endpoint, tls=TlsSettings(str(pki["ca"].certificate)))
    assert "nothing listens on 127.0.0.1" in reason, reason


@pytest.fixture
def mtls_broker(pki):
    """A router demanding client certificates signed by the good CA, with per-robot ACL."""
    endpoint = f"tls/127.0.0.1:{free_port()}"
    tls = TlsSettings(str(pki["ca"].certificate), str(pki["broker"].certificate),
                      str(pki["broker"].private_key), mutual=True)
    grants = robot_grants({"agent-a": [0, 1, 2], "agent-b": [3, 4, 5]},
                          inbound=lambda r: [f"run/robot/{r}/to-broker/**"],
                          outbound=lambda r: [f"run/robot/{r}/from-broker/**"],
                          by="cert_common_names")
    with session("router", endpoint,
                 tls_listen_settings(tls) | access_control_settings(grants)) as router:
        yield endpoint, router


def client_tls(pki, name: str) -> TlsSettings:
    return TlsSettings(str(pki["ca"].certificate), str(pki[name].certificate),
                       str(pki[name].private_key), mutual=True)


def test_mtls_without_a_client_certificate_is_refused(pki, mtls_broker):
    endpoint, _router = mtls_broker
    tls = TlsSettings(str(pki["ca"].certificate))
    refused(endpoint, tls_connect_settings(tls))
    reason = explain_connect_failure(endpoint, tls=tls)
    assert "requires a client certificate" in reason, reason


def test_mtls_with_a_certificate_from_another_ca_is_refused(pki, mtls_broker):
    endpoint, _router = mtls_broker
    tls = client_tls(pki, "rogue_agent")
    refused(endpoint, tls_connect_settings(tls))
    reason = explain_connect_failure(endpoint, tls=tls)
    assert "rejected our client certificate" in reason, reason


def test_mtls_identity_is_the_certificate_common_name(pki, mtls_broker):
    endpoint, router = mtls_broker
    with session("client", endpoint, tls_connect_settings(client_tls(pki, "agent_a"))) as a:
        round_trip(router, a, "run/robot/1/to-broker/command")
        # The broker sees the authenticated name of each link (not a claimed session id).
        names = {link.auth_identifier for link in router.info.links()}
        assert "agent-a" in names


def acl_checks(router: zenoh.Session, intruder: zenoh.Session, victim: zenoh.Session) -> None:
    """``intruder`` runs robots 0-2, ``victim`` robot 3: the intruder must neither reach the
    broker on robot 3's keys nor receive what the broker sends to robot 3."""
    received: list[str] = []
    got_own = threading.Event()

    def on_inbound(sample: zenoh.Sample) -> None:
        received.append(f"{sample.key_expr}={sample.payload.to_bytes().decode()}")
        if sample.payload.to_bytes() == b"sentinel":
            got_own.set()

    inbound = router.declare_subscriber("run/robot/*/to-broker/**", on_inbound)
    eavesdropped: list[str] = []
    own_arrived = threading.Event()

    def on_everything(sample: zenoh.Sample) -> None:
        eavesdropped.append(str(sample.key_expr))
        if str(sample.key_expr) == "run/robot/0/from-broker/sensing":
            own_arrived.set()

    # Its own robot's key (allowed), robot 3's key and everything (both denied by the ACL:
    # a declaration on keys outside the grant is dropped at the router).
    spies = [intruder.declare_subscriber(key, on_everything) for key in
             ("run/robot/0/from-broker/**", "run/robot/3/from-broker/**", "**")]
    try:
        for key in ("run/robot/3/to-broker/command", "run/robot/*/to-broker/command",
                    "run/robot/**"):
            intruder.put(key, b"forged")
        victim.put("run/robot/3/to-broker/command", b"genuine")
        intruder.put("run/robot/0/to-broker/command", b"sentinel")
        assert got_own.wait(10), f"the intruder's own robot was blocked too: {received}"
        # Samples from one session arrive in order: the forged ones would be here by now.
        assert "run/robot/0/to-broker/command=sentinel" in received
        assert not [r for r in received if r.endswith("=forged")], received
        # The subscription may reach the router after our first puts: repeat until our own
        # robot's message arrives, then check robot 3's never did.
        for _ in range(100):
            router.put("run/robot/3/from-broker/sensing", b"private")
            router.put("run/robot/0/from-broker/sensing", b"own")
            if own_arrived.wait(0.1):
                break
        assert own_arrived.is_set(), "the intruder never received its own robot's sensing"
        assert "run/robot/3/from-broker/sensing" not in eavesdropped, eavesdropped
    finally:
        for spy in spies:
            spy.undeclare()
        inbound.undeclare()


def test_mtls_access_control_binds_robots_to_certificates(pki, mtls_broker):
    endpoint, router = mtls_broker
    with (session("client", endpoint, tls_connect_settings(client_tls(pki, "agent_a"))) as a,
          session("client", endpoint, tls_connect_settings(client_tls(pki, "agent_b"))) as b):
        acl_checks(router, intruder=a, victim=b)


@pytest.fixture
def password_broker(tmp_path):
    """A plain-TCP router admitting two users, each allowed only its own robots."""
    endpoint = f"tcp/127.0.0.1:{free_port()}"
    users = [Credentials("agent-a", "secret-a"), Credentials("agent-b", "secret-b")]
    dictionary = write_dictionary(tmp_path / "users", users)
    grants = robot_grants({"agent-a": [0, 1, 2], "agent-b": [3, 4, 5]},
                          inbound=lambda r: [f"run/robot/{r}/to-broker/**"],
                          outbound=lambda r: [f"run/robot/{r}/from-broker/**"])
    with session("router", endpoint, dictionary_settings(str(dictionary))
                 | access_control_settings(grants)) as router:
        yield endpoint, router


def test_password_right_connects_wrong_or_none_is_refused(password_broker):
    endpoint, router = password_broker
    right = Credentials("agent-a", "secret-a")
    with session("client", endpoint, credentials_settings(right)) as client:
        round_trip(router, client, "run/robot/2/to-broker/x")
    wrong = Credentials("agent-a", "guess")
    refused(endpoint, credentials_settings(wrong))
    assert "wrong password" in explain_connect_failure(endpoint, credentials=wrong)
    refused(endpoint, {})
    assert "user and password" in explain_connect_failure(endpoint)


def test_password_access_control_binds_robots_to_users(password_broker):
    endpoint, router = password_broker
    with (session("client", endpoint,
                  credentials_settings(Credentials("agent-a", "secret-a"))) as a,
          session("client", endpoint,
                  credentials_settings(Credentials("agent-b", "secret-b"))) as b):
        acl_checks(router, intruder=a, victim=b)


def test_source_info_is_a_claim_not_an_identity(password_broker):
    """Finding for docs/security.md: a sample's source_info is whatever the sender wrote."""
    endpoint, router = password_broker
    with (session("client", endpoint,
                  credentials_settings(Credentials("agent-a", "secret-a"))) as a,
          session("client", endpoint,
                  credentials_settings(Credentials("agent-b", "secret-b"))) as b):
        seen: list = []
        arrived = threading.Event()

        def on_sample(sample: zenoh.Sample) -> None:
            seen.append(sample.source_info)
            arrived.set()

        subscriber = router.declare_subscriber("run/robot/0/to-broker/**", on_sample)
        try:
            a.put("run/robot/0/to-broker/x", b"1", source_info=zenoh.SourceInfo(b.id, 7))
            assert arrived.wait(10)
        finally:
            subscriber.undeclare()
        # Sent by a, yet it names b's session: the broker cannot trust it.
        assert str(seen[0].source_id.zid) == str(b.zid()) != str(a.zid())


def test_a_grant_must_let_the_brokers_subscription_through(tmp_path):
    """Finding for docs/security.md: an agent's declared publisher sends nothing unless the
    router tells it about the broker's (wider) subscription; node_grants allows exactly that."""
    from runtime import wire
    from runtime.security import node_grants

    dictionary = write_dictionary(tmp_path / "users", [Credentials("agent-a", "pw")])
    results = {}
    for with_matching in (True, False):
        acl = access_control_settings(node_grants("run", {"agent-a": (0, 1)}, "usernames"))
        if not with_matching:
            rules = acl["access_control"]["rules"]
            rules[:] = [r for r in rules if not r["id"].endswith("/matching")]
            for policy in acl["access_control"]["policies"]:
                policy["rules"] = [r for r in policy["rules"] if not r.endswith("/matching")]
        endpoint = f"tcp/127.0.0.1:{free_port()}"
        got = []
        arrived = threading.Event()

        def on_up(sample, got=got, arrived=arrived):
            got.append(sample)
            if len(got) == 5:
                arrived.set()

        with session("router", endpoint, dictionary_settings(str(dictionary)) | acl) as router:
            subscriber = router.declare_subscriber(wire.all_up_keys("run"), on_up)
            with session("client", endpoint,
                         credentials_settings(Credentials("agent-a", "pw"))) as agent:
                publisher = agent.declare_publisher(wire.up_key("run", "agent-a"))
                sent = 0
                for _ in range(100):  # like an agent's Join: repeat until something arrives
                    publisher.put(b"join")
                    sent += 1
                    if arrived.wait(0.02) or len(got) >= 2:
                        break
                for _ in range(5):
                    publisher.put(b"x")
                    sent += 1
                arrived.wait(5 if with_matching else 0.5)
            subscriber.undeclare()
        results[with_matching] = (len(got), sent)
    print(f"puts arrived/sent: with the matching rule {results[True]}, without {results[False]}")
    assert results[True][0] >= 5 and results[True][0] == results[True][1], results
    # Without it the publisher drops its puts: on an idle machine all but at most the first
    # (at most 1 of 105); under heavy load a few early ones slip through before the router's
    # view reaches it (3 of 8 seen at load 15), but never all of them.
    assert results[False][0] < results[False][1] and results[False][0] < 5, results
