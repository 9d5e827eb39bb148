"""``ma2k certs`` and the secure profile's configuration, without a network."""

from __future__ import annotations

import datetime
import json
import os
import stat
from pathlib import Path

import pytest
from cryptography import x509
from cryptography.x509.oid import ExtendedKeyUsageOID, NameOID

from ma2k_bus import cli
from ma2k_bus.bus import credentials, secure
from ma2k_bus.errors import ConfigError
from ma2k_bus.proto import keys

DEPLOY = Path(__file__).parents[2] / "deploy" / "secure"


def load(path: Path) -> x509.Certificate:
    return x509.load_pem_x509_certificate(path.read_bytes())


def test_a_ca_and_a_key_and_certificate_per_role_signed_by_it(tmp_path: Path) -> None:
    written = credentials.make_credentials(tmp_path / "creds", hosts=["198.18.0.1", "router.lab"], days=30)
    assert sorted(written) == sorted(credentials.files(tmp_path / "creds"))
    ca = load(tmp_path / "creds" / "ca.pem")
    assert ca.extensions.get_extension_for_class(x509.BasicConstraints).value.ca
    for role in credentials.ROLES:
        cert = load(credentials.certificate_file(tmp_path / "creds", role))
        cert.verify_directly_issued_by(ca)
        assert cert.subject.get_attributes_for_oid(NameOID.COMMON_NAME)[0].value == f"ma2k-{role}"
        assert not cert.extensions.get_extension_for_class(x509.BasicConstraints).value.ca
        usages = cert.extensions.get_extension_for_class(x509.ExtendedKeyUsage).value
        assert ExtendedKeyUsageOID.CLIENT_AUTH in usages
        assert (ExtendedKeyUsageOID.SERVER_AUTH in usages) == (role == "router")
        days = cert.not_valid_after_utc - datetime.datetime.now(datetime.timezone.utc)
        assert datetime.timedelta(days=29) < days <= datetime.timedelta(days=30)
    router = load(credentials.certificate_file(tmp_path / "creds", "router"))
    names = router.extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    assert [str(ip) for ip in names.get_values_for_type(x509.IPAddress)] == ["198.18.0.1"]
    assert names.get_values_for_type(x509.DNSName) == ["router.lab"]


def test_the_router_is_valid_for_loopback_unless_told_otherwise(tmp_path: Path) -> None:
    credentials.make_credentials(tmp_path)
    names = load(tmp_path / "router.pem").extensions.get_extension_for_class(x509.SubjectAlternativeName).value
    assert [str(ip) for ip in names.get_values_for_type(x509.IPAddress)] == ["127.0.0.1"]
    assert names.get_values_for_type(x509.DNSName) == ["localhost"]


def test_private_keys_are_readable_by_their_owner_alone_whatever_the_umask(tmp_path: Path) -> None:
    old = os.umask(0)
    try:
        credentials.make_credentials(tmp_path)
    finally:
        os.umask(old)
    for role in credentials.ROLES:
        assert stat.S_IMODE(credentials.key_file(tmp_path, role).stat().st_mode) == 0o600
        assert stat.S_IMODE(credentials.certificate_file(tmp_path, role).stat().st_mode) == 0o644
    assert not list(tmp_path.glob(".*")), "a temporary or probe file was left behind"


def test_existing_credentials_are_kept_unless_forced(tmp_path: Path) -> None:
    credentials.make_credentials(tmp_path)
    before = {p.name: p.read_bytes() for p in credentials.files(tmp_path)}
    with pytest.raises(ConfigError, match="already holds credentials.*--force"):
        credentials.make_credentials(tmp_path)
    assert {p.name: p.read_bytes() for p in credentials.files(tmp_path)} == before
    (tmp_path / "searcher.key").chmod(0o644)
    credentials.make_credentials(tmp_path, force=True)
    assert load(tmp_path / "ca.pem") != x509.load_pem_x509_certificate(before["ca.pem"])
    assert stat.S_IMODE((tmp_path / "searcher.key").stat().st_mode) == 0o600


def test_one_existing_file_of_the_set_is_enough_to_refuse(tmp_path: Path) -> None:
    (tmp_path / "robotd.key").write_text("someone's key")
    with pytest.raises(ConfigError, match="robotd.key"):
        credentials.make_credentials(tmp_path)
    assert (tmp_path / "robotd.key").read_text() == "someone's key"
    assert not (tmp_path / "ca.pem").exists()


@pytest.mark.parametrize("kwargs,message", [
    ({"days": 0}, "--days"), ({"days": 3651}, "--days"), ({"days": True}, "--days"),
    ({"hosts": ["a b"]}, "neither an IP address nor a DNS name"), ({"hosts": ["-x.lab"]}, "DNS name"),
    ({"hosts": [""]}, "DNS name"), ({"hosts": []}, "at least one --host"),
])
def test_bad_parameters_are_refused_before_anything_is_written(tmp_path: Path, kwargs: dict, message: str) -> None:
    with pytest.raises(ConfigError, match=message):
        credentials.make_credentials(tmp_path / "creds", **kwargs)
    assert not (tmp_path / "creds").exists()


def test_an_out_that_is_a_file_or_cannot_be_written_is_one_line(tmp_path: Path, capsys) -> None:
    afile = tmp_path / "file"
    afile.write_text("x")
    assert cli.main(["certs", "--out", str(afile)]) == 2
    assert capsys.readouterr().err.strip() == f"ma2k certs: cannot write the credentials in {afile}: it is a file, not a folder"
    assert cli.main(["certs", "--out", str(afile / "below")]) == 2
    err = capsys.readouterr().err
    assert err.startswith("ma2k certs: cannot write the credentials in") and err.count("\n") == 1
    if os.geteuid() != 0:  # root writes anywhere
        locked = tmp_path / "locked"
        locked.mkdir(mode=0o500)
        assert cli.main(["certs", "--out", str(locked)]) == 2
        assert "Permission denied" in capsys.readouterr().err


def test_the_command_writes_the_credentials_and_each_roles_configuration(tmp_path: Path, capsys) -> None:
    out = tmp_path / "creds"
    assert cli.main(["certs", "--out", str(out), "--host", "198.18.0.1", "--days", "7"]) == 0
    said = capsys.readouterr().out
    assert f"wrote 16 files in {out}" in said and "198.18.0.1" in said
    searcher = json.loads((out / "zenoh-searcher.json5").read_text().split("\n", 2)[2])
    assert searcher["connect"]["endpoints"] == ["tls/198.18.0.1:7447"]
    assert searcher["transport"]["link"]["tls"]["connect_certificate"] == str((out / "searcher.pem").resolve())
    router = json.loads((out / "zenoh-router.json5").read_text().split("\n", 2)[2])
    assert router["access_control"] == secure.access_control()
    assert cli.main(["certs", "--out", str(out)]) == 2
    assert "already holds credentials" in capsys.readouterr().err


def test_the_shipped_profile_is_what_ma2k_certs_writes() -> None:
    for role in credentials.ROLES:
        assert (DEPLOY / f"zenoh-{role}.json5").read_text() == secure.shipped(role), (
            f"deploy/secure/zenoh-{role}.json5 is not what the code makes: "
            "python -m ma2k_bus.bus.secure deploy/secure")


def test_access_control_denies_by_default_and_names_each_role_by_its_certificate() -> None:
    acl = secure.access_control("lab")
    assert acl["enabled"] is True and acl["default_permission"] == "deny"
    assert {s["id"]: s["cert_common_names"] for s in acl["subjects"]} == {
        r: [f"ma2k-{r}"] for r in ("parent", "searcher", "robotd", "observer")}
    rules = {r["id"]: r for r in acl["rules"]}
    for policy in acl["policies"]:
        assert policy["subjects"] == [policy["id"]]
        assert all(rules[i]["permission"] == "allow" for i in policy["rules"])
        assert all(k.startswith("lab/") for i in policy["rules"] for k in rules[i]["key_exprs"])


def allowed(role: str, flow: str, message: str, key: str) -> bool:
    import zenoh
    return any(g.role == role and g.flow == flow and message in g.messages
               and any(zenoh.KeyExpr(k).includes(zenoh.KeyExpr(key)) for k in g.key_exprs)
               for g in secure.grants())


@pytest.mark.parametrize("message,key,owner", [
    ("query", keys.searcher_request("a"), "parent"), ("query", keys.robot_command("ma2000"), "parent"),
    ("put", keys.request("s1", "X"), "parent"), ("put", keys.result("s1"), "parent"),
    ("put", keys.batch("s1", "X"), "searcher"), ("put", keys.term("s1", "Y"), "searcher"),
    ("put", keys.half("s1", "X"), "searcher"), ("declare_queryable", keys.searcher_request("a"), "searcher"),
    ("reply", keys.searcher_status("a"), "searcher"), ("liveliness_token", keys.searcher_token("a"), "searcher"),
    ("declare_queryable", keys.robot_command("ma2000"), "robotd"), ("put", keys.robot_status("ma2000"), "robotd"),
    ("reply", keys.robot_command("ma2000"), "robotd"), ("liveliness_token", keys.robot_token("ma2000"), "robotd"),
    ("declare_subscriber", keys.everything(), "observer"),
])
def test_each_thing_is_granted_to_its_one_role(message: str, key: str, owner: str) -> None:
    for role in ("parent", "searcher", "robotd", "observer"):
        assert allowed(role, "ingress", message, key) == (role == owner), (role, message, key)


def test_the_observer_only_subscribes() -> None:
    assert {m for g in secure.grants() if g.role == "observer" and g.flow == "ingress" for m in g.messages} == \
        {"declare_subscriber"}


def test_replay_publishes_each_key_as_the_role_that_owns_it() -> None:
    assert secure.publisher_role(keys.batch("s1", "X")) == "searcher"
    assert secure.publisher_role(keys.request("s1", "Y")) == "parent"
    assert secure.publisher_role(keys.robot_status("ma2000")) == "robotd"
    assert secure.publisher_role(keys.robot_command("ma2000")) is None
    assert secure.publisher_role("elsewhere/x") is None


def test_secure_endpoints_are_tls_and_credentials_must_be_there(tmp_path: Path) -> None:
    credentials.make_credentials(tmp_path)
    with pytest.raises(ConfigError, match="every endpoint is TLS: --connect tcp/127.0.0.1:7447 should be "
                                          "tls/127.0.0.1:7447"):
        secure.bus_options(tmp_path, "searcher", connect=("tcp/127.0.0.1:7447",))
    with pytest.raises(ConfigError, match="--listen"):
        secure.bus_options(tmp_path, "router", listen=("tcp/0.0.0.0:7447",))
    assert secure.bus_options(tmp_path, "router").listen == ("tls/127.0.0.1:7447",)
    assert secure.bus_options(tmp_path, "parent").connect == ("tls/127.0.0.1:7447",)
    (tmp_path / "robotd.key").unlink()
    with pytest.raises(ConfigError, match="no robotd.key there"):
        secure.bus_options(tmp_path, "robotd")
    with pytest.raises(ConfigError, match="no role"):
        secure.settings(tmp_path, "admin")


def test_every_bus_command_takes_secure_and_refuses_a_missing_folder(tmp_path: Path, capsys) -> None:
    missing = str(tmp_path / "none")
    for argv in (["searcher"], ["router"], ["robotd"], ["record", "--out", str(tmp_path / "r.mcap")],
                 ["plan", "--scenario", "one-wall", "--distributed"], ["bench", "bus"],
                 ["replay", str(Path(__file__).parents[1] / "data" / "one-wall-lockstep.mcap")]):
        assert cli.main([*argv, "--secure", missing]) == 2, argv
        err = capsys.readouterr().err
        assert "no ca.pem there" in err and err.count("\n") == 1, (argv, err)
