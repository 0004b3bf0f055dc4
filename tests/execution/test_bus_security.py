"""Access control on the bus, on loopback: Zenoh's TLS and user/password, with a throw-away CA made here."""

import threading
import time

import pytest

from hredm.errors import BusError, ConfigError, DataFileError
from hredm.execution.bus.session import BusConfig, open_session
from tests.execution.helpers import free_port


def router_config(pki, endpoint, tls=True):
    return BusConfig(
        listen=(endpoint,),
        mode="router",
        tls_certificate=str(pki / "cert.pem") if tls else None,
        tls_key=str(pki / "key.pem") if tls else None,
        users_file=str(pki / "users.txt"),
    )


def client_config(pki, endpoint, user, password, ca="ca.pem"):
    return BusConfig(
        connect=(endpoint,),
        mode="client",
        tls_root_ca=str(pki / ca) if ca else None,
        user=user,
        password=password,
    )


def refused(config):
    with pytest.raises(BusError, match="cannot open the bus") as error, open_session(config):
        pass
    return str(error.value)


def test_known_users_over_tls_exchange_samples(pki):
    endpoint = f"tls/localhost:{free_port()}"
    got, heard = [], threading.Event()

    def receive(sample):
        got.append(sample.payload.to_bytes())
        heard.set()

    with (
        open_session(router_config(pki, endpoint)),
        open_session(client_config(pki, endpoint, "service", "service-secret")) as service,
    ):
        service.declare_subscriber("hredm/robots/robot1/hello", receive)
        with open_session(client_config(pki, endpoint, "robot1", "robot-secret")) as robot:
            deadline = time.monotonic() + 5
            while not heard.is_set() and time.monotonic() < deadline:
                robot.put("hredm/robots/robot1/hello", b"hi")
                heard.wait(0.1)
    assert got and got[0] == b"hi"


def test_a_wrong_password_no_password_or_no_trusted_ca_is_refused(pki):
    endpoint = f"tls/localhost:{free_port()}"
    with open_session(router_config(pki, endpoint)):
        wrong = refused(client_config(pki, endpoint, "robot1", "guess"))
        assert "guess" not in wrong and "wrong user or password" in wrong
        refused(client_config(pki, endpoint, None, None))
        refused(client_config(pki, endpoint, "robot1", "robot-secret", ca="cert.pem"))  # not the CA
    plain = f"tcp/127.0.0.1:{free_port()}"
    with open_session(router_config(pki, plain, tls=False)):  # user/password is enforced on tcp/ too
        refused(BusConfig(connect=(plain,), mode="client"))


def test_bad_security_settings_are_clear_errors(pki, tmp_path):
    cases = [
        (BusConfig(tls_certificate=str(pki / "cert.pem")), ConfigError, "certificate and its key go together"),
        (BusConfig(user="robot1"), ConfigError, "user and their password go together"),
        (BusConfig(listen=("tls/localhost:1",)), ConfigError, "needs a TLS certificate and key"),
        (BusConfig(connect=("tls/localhost:1",)), ConfigError, "needs the CA certificate to trust"),
        (BusConfig(tls_root_ca=str(tmp_path / "nope.pem")), DataFileError, "file not found"),
    ]
    for config, error, message in cases:
        with pytest.raises(error, match=message), open_session(config):
            pass
    assert "robot-secret" not in repr(client_config(pki, "tls/localhost:1", "robot1", "robot-secret"))
