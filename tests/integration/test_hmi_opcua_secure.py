"""A rig's OPC UA endpoint: Basic256Sha256 Sign & Encrypt only, the server's certificate,
and only the client certificates the rig trusts; an operator's credentials still needed
to write."""

from __future__ import annotations

import asyncio
import socket
import subprocess
from pathlib import Path

import pytest
from asyncua import Client, ua
from asyncua.crypto.cert_gen import setup_self_signed_certificate
from asyncua.crypto.security_policies import SecurityPolicyBasic256Sha256
from asyncua.crypto.uacrypto import CertProperties
from asyncua.ua.uaerrors import BadUserAccessDenied
from conftest import PASSWORDS, hmi_bench
from cryptography.x509.oid import ExtendedKeyUsageOID

from controller.hmi.opcua_server import APPLICATION_URI
from controller.operator import OperatorAction

pytestmark = [pytest.mark.network, pytest.mark.process]

CLIENT_URI = "urn:stickslip:test:hmi"
BENCH_CA = Path(__file__).resolve().parents[2] / "deploy" / "bench-ca.sh"


def _certificate(folder: Path, name: str, uri: str, use) -> tuple[Path, Path]:
    keys = folder.parent / "keys"  # beside, not in, a folder of trusted certificates
    keys.mkdir(exist_ok=True)
    key, cert = keys / f"{name}.pem", folder / f"{name}.der"
    asyncio.run(
        setup_self_signed_certificate(
            key, cert, uri, socket.gethostname(), [use], {"organizationName": "stickslip test"}
        )
    )
    return cert, key


@pytest.fixture
def rig(tmp_path):
    server_cert, server_key = _certificate(
        tmp_path, "server", APPLICATION_URI, ExtendedKeyUsageOID.SERVER_AUTH
    )
    trusted = tmp_path / "trusted"
    trusted.mkdir()
    client_cert, client_key = _certificate(
        trusted, "hmi", CLIENT_URI, ExtendedKeyUsageOID.CLIENT_AUTH
    )
    rogue = tmp_path / "rogue"
    rogue.mkdir()
    rogue_cert, rogue_key = _certificate(
        rogue, "rogue", CLIENT_URI, ExtendedKeyUsageOID.CLIENT_AUTH
    )
    with hmi_bench(
        tmp_path,
        web=False,
        opcua_security="sign_encrypt",
        opcua_certificate=str(server_cert),
        opcua_private_key=str(server_key),
        opcua_trusted_clients=[str(trusted)],
    ) as bench:
        yield bench, server_cert, (client_cert, client_key), (rogue_cert, rogue_key)


async def _secure_write(url, server_cert, cert_key, user, value, uri=CLIENT_URI):
    client = Client(url)
    client.application_uri = uri
    await client.set_security(
        SecurityPolicyBasic256Sha256,
        CertProperties(str(cert_key[0]), "pem" if cert_key[0].suffix == ".pem" else "der"),
        CertProperties(str(cert_key[1]), "pem"),
        server_certificate=str(server_cert),
        mode=ua.MessageSecurityMode.SignAndEncrypt,
    )
    if user is not None:
        client.set_user(user)
        client.set_password(PASSWORDS[user])
    async with client:
        idx = await client.get_namespace_index("urn:stickslip:controller")
        node = client.get_node(f"ns={idx};s=StickSlipController.Setpoint")
        await node.write_value(ua.DataValue(ua.Variant(value, ua.VariantType.Double)))


def test_a_trusted_client_with_an_operator_writes_over_sign_and_encrypt(rig):
    bench, server_cert, trusted, _ = rig
    asyncio.run(_secure_write(bench.opcua_url, server_cert, trusted, "driller", 6.0))
    with pytest.raises(BadUserAccessDenied):  # encrypted, but anonymous: read only
        asyncio.run(_secure_write(bench.opcua_url, server_cert, trusted, None, 7.0))
    assert [s.action for s in bench.inbox.drain()] == [OperatorAction(setpoint=6.0)]


def test_an_untrusted_certificate_or_no_security_gets_no_session(rig):
    bench, server_cert, _, rogue = rig
    with pytest.raises(Exception):  # noqa: B017 - refused in the handshake, however it says so
        asyncio.run(_secure_write(bench.opcua_url, server_cert, rogue, "driller", 6.0))

    async def plain():
        async with Client(bench.opcua_url) as client:
            await client.get_namespace_index("urn:stickslip:controller")

    with pytest.raises(Exception):  # noqa: B017 - the endpoint offers no None policy
        asyncio.run(plain())
    assert bench.inbox.drain() == []


def test_the_bench_ca_certificates_work_as_a_rig_s_would(tmp_path):
    """deploy/bench-ca.sh's OPC UA certificates: the controller's server certificate, the
    HMI's client certificate, both signed by the CA the trusted folder holds."""
    pki = tmp_path / "pki"
    subprocess.run(["bash", str(BENCH_CA), str(pki)], check=True, capture_output=True)
    opcua = pki / "opcua"
    with hmi_bench(
        tmp_path,
        web=False,
        opcua_security="sign_encrypt",
        opcua_certificate=str(opcua / "controller.pem"),
        opcua_private_key=str(opcua / "controller.key"),
        opcua_trusted_clients=[str(opcua / "trusted")],
    ) as bench:
        hmi = (opcua / "hmi.pem", opcua / "hmi.key")
        server = opcua / "controller.pem"
        asyncio.run(
            _secure_write(bench.opcua_url, server, hmi, "driller", 6.5, "urn:stickslip:hmi")
        )
        assert [s.action for s in bench.inbox.drain()] == [OperatorAction(setpoint=6.5)]
