"""docker/ stays consistent with the package manifests, requirements.txt and the workspace.

The image (docker/Dockerfile, FROM ros:jazzy-ros-base: Ubuntu 24.04, Python 3.12) must apt-install
the Debian package of every rosdep key of every package.xml. Key -> Debian package:
- ROS package keys (``rclpy``, ``nav_msgs``, ...): ``ros-jazzy-<key with '_' -> '-'>``;
- system keys ``python3-*``: the Debian package of the same name;
- any other system key: add it to ``SYSTEM_KEYS`` (until then the mapping test fails).
Checked tags: depend, build_depend, build_export_depend, buildtool_depend, exec_depend.
Exempt: the workspace's own ``ductbot_*`` packages (colcon builds them) and test_depend keys (the
image runs the stack, it does not run the tests). No buildtool key is exempt: ros-base already
ships ament_cmake and rosidl_default_generators, but the Dockerfile installs them explicitly so
the image does not depend on what the base metapackage happens to contain (a no-op in apt).
A ``ros-jazzy-*`` package that no manifest asks for is allowed only when declared in the
Dockerfile as ``# extra: <package> -- <reason>``. pip pins must equal requirements.txt.
ROS-free: xml.etree, re, yaml.
"""

from __future__ import annotations

import re
import subprocess
import xml.etree.ElementTree as ET
from collections.abc import Iterator
from pathlib import Path
from typing import Any

import pytest
import yaml

from ductbot_control.core.nested import flatten

from workspace_files import console_scripts

ROOT = Path(__file__).resolve().parents[1]
DOCKERFILE = ROOT / "docker" / "Dockerfile"
COMPOSE = ROOT / "docker" / "compose.yaml"
# docker/Dockerfile.pypi's graph on the host network (compose_host.py runs it without compose)
COMPOSE_HOST = ROOT / "docker" / "compose.host.yaml"
ENTRYPOINT = ROOT / "docker" / "entrypoint.sh"
REQUIREMENTS = ROOT / "requirements.txt"
MANIFESTS = sorted(ROOT.glob("ductbot_*/package.xml"))
WORKSPACE_PREFIX = "ductbot_"
DEP_TAGS = ("depend", "build_depend", "build_export_depend", "buildtool_depend", "exec_depend")
ROS_DEBIAN_PREFIX = "ros-jazzy-"
# rosdep system keys whose Debian package is not the key itself (python3-* map to themselves).
SYSTEM_KEYS: dict[str, str] = {}
# Bag I/O that no rosdep key provides: the Dockerfile must pip-install these (pinned).
REQUIRED_PIP = ("mcap", "mcap-ros2-support", "rosbags")
EXTRA_RE = re.compile(r"^#\s*extra:\s*(\S+)\s*(?:--\s*(.*?))?\s*$")


# --- parsing -----------------------------------------------------------------------------------
def manifest_keys(path: Path) -> set[str]:
    """Rosdep keys of a package.xml's DEP_TAGS, without the workspace's own packages."""
    keys = set()
    for tag in DEP_TAGS:
        for element in ET.parse(path).getroot().iter(tag):
            if "condition" in element.attrib:
                raise ValueError(f"{path}: <{tag} condition=...> is not supported by this test: "
                                 f"{element.attrib['condition']!r}")
            key = (element.text or "").strip()
            if not key:
                raise ValueError(f"{path}: empty <{tag}>")
            if not key.startswith(WORKSPACE_PREFIX):
                keys.add(key)
    return keys


def debian_package(key: str) -> str:
    """The Debian package (Ubuntu 24.04, Jazzy) of a rosdep key."""
    if key in SYSTEM_KEYS:
        return SYSTEM_KEYS[key]
    if key.startswith("python3-"):
        return key
    if not re.fullmatch(r"[a-z][a-z0-9_]*", key):
        raise ValueError(f"rosdep key {key!r} is neither a ROS package name nor a python3-* key: "
                         "add its Debian package to SYSTEM_KEYS")
    return ROS_DEBIAN_PREFIX + key.replace("_", "-")


def instructions(dockerfile: str) -> list[str]:
    """Logical Dockerfile instructions: continuations joined, comment lines dropped."""
    result: list[str] = []
    current: list[str] = []
    for line in dockerfile.splitlines():
        stripped = line.strip()
        if not stripped or stripped.startswith("#"):
            continue  # Docker removes comment lines, also inside a continuation
        if stripped.endswith("\\"):
            current.append(stripped[:-1].strip())
            continue
        current.append(stripped)
        result.append(" ".join(current))
        current = []
    if current:
        raise ValueError(f"Dockerfile ends inside a continued instruction: {' '.join(current)!r}")
    return result


def shell_commands(dockerfile: str) -> Iterator[list[str]]:
    """Word lists of the simple commands of every RUN instruction (split at && || ; |)."""
    for instruction in instructions(dockerfile):
        keyword, _, body = instruction.partition(" ")
        if keyword.upper() == "RUN":
            for command in re.split(r"&&|\|\||;|\|", body):
                yield command.split()


def installed_by(dockerfile: str, *installer: str) -> list[str]:
    """Non-option arguments after ``<installer...> install`` (e.g. apt-get, or pip)."""
    packages: list[str] = []
    for words in shell_commands(dockerfile):
        for i in range(len(words) - len(installer)):
            if tuple(words[i:i + len(installer)]) == installer and words[i + len(installer)] == (
                    "install"):
                packages += [w for w in words[i + len(installer) + 1:] if not w.startswith("-")]
    return packages


def apt_packages(dockerfile: str) -> list[str]:
    return installed_by(dockerfile, "apt-get")


def normalized(name: str) -> str:
    """PEP 503 name normalization."""
    return re.sub(r"[-_.]+", "-", name).lower()


def pins(requirements: list[str], where: str) -> dict[str, str]:
    """``{normalized name: version}`` of ``name==version`` lines; anything else is an error."""
    result = {}
    for requirement in requirements:
        match = re.fullmatch(r"([A-Za-z0-9][A-Za-z0-9._-]*)==(\S+)", requirement)
        if match is None:
            raise ValueError(f"{where}: {requirement!r} is not pinned as name==version")
        result[normalized(match[1])] = match[2]
    return result


def pip_pins(dockerfile: str) -> dict[str, str]:
    return pins(installed_by(dockerfile, "pip") + installed_by(dockerfile, "pip3")
                + installed_by(dockerfile, "python3", "-m", "pip"), "Dockerfile")


def requirement_pins(text: str) -> dict[str, str]:
    lines = [line.split("#")[0].strip() for line in text.splitlines()]
    return pins([line for line in lines if line], "requirements.txt")


def declared_extras(dockerfile: str) -> dict[str, str]:
    """``{package: reason}`` of the Dockerfile's ``# extra: <package> -- <reason>`` lines."""
    extras = {}
    for line in dockerfile.splitlines():
        match = EXTRA_RE.match(line.strip())
        if match:
            extras[match[1]] = match[2] or ""
    return extras


def missing_packages(manifest: Path, dockerfile: str) -> list[str]:
    """Debian packages a manifest needs that the Dockerfile does not apt-install."""
    installed = set(apt_packages(dockerfile))
    return sorted(p for p in map(debian_package, manifest_keys(manifest)) if p not in installed)


def required_by() -> dict[str, list[str]]:
    """``{Debian package: [packages whose manifest needs it]}`` over the workspace."""
    needed: dict[str, list[str]] = {}
    for manifest in MANIFESTS:
        for key in manifest_keys(manifest):
            needed.setdefault(debian_package(key), []).append(manifest.parent.name)
    return needed


@pytest.fixture(scope="module")
def dockerfile() -> str:
    return DOCKERFILE.read_text()


def load_compose(path: Path) -> dict[str, Any]:
    data = yaml.safe_load(path.read_text())
    assert isinstance(data, dict)
    return data


@pytest.fixture(scope="module")
def compose() -> dict[str, Any]:
    return load_compose(COMPOSE)


@pytest.fixture(scope="module", params=[COMPOSE, COMPOSE_HOST], ids=lambda p: p.name)
def any_compose(request: pytest.FixtureRequest) -> dict[str, Any]:
    """Either compose file: the checks of the node commands hold for both."""
    return load_compose(request.param)


def program(words: list[str]) -> tuple[str, str]:
    """``(package, executable)`` of ``ros2 run P E ...`` (full ROS image) or ``node P E ...``
    (docker/entrypoint-pypi.sh, the PyPI image, which has no ros2 CLI)."""
    if "node" in words[:1]:
        return words[1], words[2]
    i = words.index("run")
    assert words[i - 1] == "ros2", words
    return words[i + 1], words[i + 2]


# --- the Dockerfile against the manifests ------------------------------------------------------
def test_the_workspace_has_its_four_manifests() -> None:
    names = {m.parent.name for m in MANIFESTS}
    assert names == {"ductbot_msgs", "ductbot_control", "ductbot_sim", "ductbot_bringup"}


def test_the_image_is_based_on_ros_jazzy_ros_base(dockerfile: str) -> None:
    froms = [i.split()[1] for i in instructions(dockerfile) if i.split()[0].upper() == "FROM"]
    assert froms == ["ros:jazzy-ros-base"]


@pytest.mark.parametrize("manifest", MANIFESTS, ids=lambda m: m.parent.name)
def test_every_manifest_dependency_is_installed(manifest: Path, dockerfile: str) -> None:
    missing = missing_packages(manifest, dockerfile)
    assert not missing, f"{manifest.relative_to(ROOT)} needs {missing}: add to docker/Dockerfile"


def test_every_ros_package_in_the_image_is_needed_or_a_declared_extra(dockerfile: str) -> None:
    needed = required_by()
    extras = declared_extras(dockerfile)
    stale = [p for p in apt_packages(dockerfile)
             if p.startswith(ROS_DEBIAN_PREFIX) and p not in needed and p not in extras]
    assert not stale, (f"no package.xml needs {stale}: remove them from docker/Dockerfile or "
                       "declare them as '# extra: <package> -- <reason>'")


def test_declared_extras_are_installed_have_a_reason_and_are_not_needed_anyway(
        dockerfile: str) -> None:
    installed = set(apt_packages(dockerfile))
    needed = required_by()
    for package, reason in declared_extras(dockerfile).items():
        assert package in installed, f"extra {package} is declared but not apt-installed"
        assert reason, f"extra {package} has no reason ('# extra: {package} -- <reason>')"
        assert package not in needed, (f"{package} is now needed by {needed[package]}: drop its "
                                       "'# extra:' line from docker/Dockerfile")


def test_apt_packages_are_listed_once(dockerfile: str) -> None:
    packages = apt_packages(dockerfile)
    assert packages, "no apt-get install found in docker/Dockerfile"
    assert len(packages) == len(set(packages)), sorted(p for p in packages if packages.count(p) > 1)


def test_a_dependency_missing_from_the_dockerfile_is_reported(tmp_path: Path,
                                                              dockerfile: str) -> None:
    manifest = tmp_path / "package.xml"
    manifest.write_text('<package format="3"><name>ductbot_x</name>'
                        "<depend>ductbot_msgs</depend><exec_depend>rclpy</exec_depend>"
                        "<exec_depend>tf2_ros_py</exec_depend>"
                        "<exec_depend>python3-scipy</exec_depend>"
                        "<test_depend>python3-pytest-timeout</test_depend></package>")
    assert missing_packages(manifest, dockerfile) == ["python3-scipy", "ros-jazzy-tf2-ros-py"]


def test_unknown_system_keys_are_rejected() -> None:
    with pytest.raises(ValueError, match="SYSTEM_KEYS"):
        debian_package("libeigen3-dev")


def test_instructions_join_continuations_and_drop_comments() -> None:
    text = ("FROM x\n# c\nRUN apt-get install -y \\\n  a \\\n# inner comment\n"
            "  b && pip install c==1\n")
    assert instructions(text) == ["FROM x", "RUN apt-get install -y a b && pip install c==1"]
    assert apt_packages(text) == ["a", "b"]
    assert pip_pins(text) == {"c": "1"}


# --- pip ----------------------------------------------------------------------------------------
def test_pip_pins_equal_requirements(dockerfile: str) -> None:
    docker = pip_pins(dockerfile)
    required = requirement_pins(REQUIREMENTS.read_text())
    for name in REQUIRED_PIP:
        assert name in docker, f"docker/Dockerfile does not pip-install {name}"
    for name, version in docker.items():
        assert name in required, f"docker/Dockerfile pip-installs {name}, not in requirements.txt"
        assert version == required[name], (f"{name}: Dockerfile pins {version}, "
                                           f"requirements.txt {required[name]}")


def test_pip_on_ubuntu_24_04_is_allowed_to_install_system_wide(dockerfile: str) -> None:
    for words in shell_commands(dockerfile):
        if "pip" in words and "install" in words:
            assert "--break-system-packages" in words, " ".join(words)


# --- workspace, entrypoint, compose ------------------------------------------------------------
def test_every_workspace_package_is_copied_into_the_image(dockerfile: str) -> None:
    copies = {tuple(i.split()[1:]) for i in instructions(dockerfile) if i.startswith("COPY ")}
    for manifest in MANIFESTS:
        name = manifest.parent.name
        assert (name, f"src/{name}") in copies, f"docker/Dockerfile does not COPY {name}"


def test_the_entrypoint_is_the_image_entrypoint_and_valid_bash(dockerfile: str) -> None:
    assert 'ENTRYPOINT ["/entrypoint.sh"]' in instructions(dockerfile)
    assert subprocess.run(["bash", "-n", str(ENTRYPOINT)], capture_output=True).returncode == 0


def test_compose_has_the_node_services_with_subnet_discovery(compose: dict[str, Any]) -> None:
    services = compose["services"]
    assert {"sim", "controller", "reference", "recorder"} <= set(services)
    for name, service in services.items():
        assert service["environment"]["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "SUBNET", name
    assert "time_mode:=realtime" in services["sim"]["command"]
    # the reference on the simulator's /clock: its t = 0 is the odometry's sim time 0
    assert "state_trigger:=clock" in services["reference"]["command"]
    assert services["recorder"]["profiles"] == ["record"]


def test_compose_host_puts_every_node_on_the_host_network_with_localhost_discovery() -> None:
    data = load_compose(COMPOSE_HOST)
    assert "networks" not in data, "compose.host.yaml must not define (bridge) networks"
    services = data["services"]
    assert set(services) == {"sim", "controller", "reference"}
    for name, service in services.items():
        assert service["network_mode"] == "host", name
        assert service["ipc"] == "host", name  # Fast DDS shared memory with the host's nodes
        assert "networks" not in service, name
        assert service["environment"]["ROS_AUTOMATIC_DISCOVERY_RANGE"] == "LOCALHOST", name
    assert "time_mode:=realtime" in services["sim"]["command"]
    assert "state_trigger:=clock" in services["reference"]["command"]


def test_compose_parameter_overrides_name_parameters_of_the_params_file(
        any_compose: dict[str, Any]) -> None:
    for name, service in any_compose["services"].items():
        words = " ".join(service["command"]).split()
        files = [words[j + 1] for j, w in enumerate(words) if w == "--params-file"]
        overrides = [words[j + 1].split(":=")[0] for j, w in enumerate(words) if w == "-p"]
        declared: set[str] = set()
        for path in files:
            package, config = re.fullmatch(r"/ws/install/(\w+)/share/\1/(config/.+\.yaml)",
                                           path).groups()
            (params,) = yaml.safe_load((ROOT / package / config).read_text()).values()
            declared |= set(flatten(params["ros__parameters"]))
        assert set(overrides) <= declared, f"{name}: {set(overrides) - declared} not declared"


def test_compose_runs_declared_executables_with_existing_params_files(
        any_compose: dict[str, Any]) -> None:
    for name, service in any_compose["services"].items():
        words = " ".join(service["command"]).split()
        package, executable = program(words)
        assert executable in console_scripts(package), f"{name}: {package} has no {executable}"
        for j, word in enumerate(words):
            if word == "--params-file":
                match = re.fullmatch(r"/ws/install/(\w+)/share/\1/(config/.+\.yaml)", words[j + 1])
                assert match, f"{name}: params file {words[j + 1]} is not an installed config"
                assert (ROOT / match[1] / match[2]).is_file(), f"{name}: {words[j + 1]}"
