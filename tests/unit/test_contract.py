"""The contract table is well formed, and docs/interface.md shows exactly it."""

import re
from pathlib import Path

import pytest
from rclpy.qos import QoSProfile

from grasp_interface import contract

ROOT = Path(__file__).resolve().parents[2]


def test_names_are_unique_and_relative():
    names = [endpoint.name for endpoint in contract.ENDPOINTS]
    assert len(names) == len(set(names))
    assert all(name and not name.startswith("/") for name in names)


@pytest.mark.parametrize("endpoint", contract.ENDPOINTS, ids=lambda e: e.name)
def test_every_endpoint_is_complete(endpoint):
    assert endpoint.kind in ("topic", "service", "action")
    providers = (contract.ENVIRONMENT, contract.LEARNER, contract.RECORDER, contract.PERCEPTION)
    assert endpoint.provider in providers
    assert endpoint.description
    assert re.fullmatch(r"\w+/(msg|srv|action)/\w+", endpoint.type_name)
    # Topics need a QoS chosen on purpose; services and actions use rclpy's.
    assert isinstance(endpoint.qos, QoSProfile) == (endpoint.kind == "topic")
    assert contract.endpoint(endpoint.name) is endpoint


def test_lockstep_topics_never_drop_a_message():
    for endpoint in (contract.COMMAND, contract.OBSERVATION):
        assert endpoint.qos.reliability == contract.CONTROL_QOS.reliability
        assert endpoint.qos.depth >= 16


def test_environment_topics_are_what_the_environment_publishes():
    assert contract.COMMAND.name not in contract.ENVIRONMENT_TOPICS
    assert contract.OBSERVATION.name in contract.ENVIRONMENT_TOPICS
    assert all(e.kind == "topic" for e in contract.ENVIRONMENT_TOPICS.values())


def test_unknown_endpoint_is_a_clear_error():
    with pytest.raises(KeyError, match="no endpoint 'comand'"):
        contract.endpoint("comand")


@pytest.mark.parametrize(
    ("namespace", "joined"),
    [
        ("", "command"),
        ("env0", "env0/command"),
        ("/env0", "/env0/command"),
        ("env0/", "env0/command"),
    ],
)
def test_join_namespace(namespace, joined):
    assert contract.join_namespace(namespace, "command") == joined


INTERFACE_DOC = ROOT / "docs" / "interface.md"
TABLE_MARKERS = (
    r"<!-- contract table: python -m grasp_interface.contract -->\n(.*?)\n"
    r"<!-- end of contract table -->"
)


def test_the_interface_page_shows_the_contract_table():
    page = INTERFACE_DOC.read_text()
    match = re.search(TABLE_MARKERS, page, re.DOTALL)
    assert match, "docs/interface.md lost its contract table markers"
    assert match[1] == contract.markdown_table(), (
        "docs/interface.md's contract table differs from grasp_interface.contract; paste the "
        "output of `python -m grasp_interface.contract` between its markers"
    )


def test_no_other_page_keeps_a_copy_of_the_contract_table():
    # A second copy would go stale unchecked: the README and the package READMEs link the page.
    pages = [ROOT / "README.md", *ROOT.glob("docs/**/*.md"), *ROOT.glob("ros2_ws/src/*/README.md")]
    copies = [
        str(page.relative_to(ROOT))
        for page in pages
        if page != INTERFACE_DOC and "contract table: python -m grasp_interface" in page.read_text()
    ]
    assert not copies, f"contract table copies outside docs/interface.md: {copies}"
