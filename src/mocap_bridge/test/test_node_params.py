"""Parameters as ROS 2 users read them: typed empty lists, descriptors, and a dump (made the
way ``ros2 param dump`` makes it) that ``--params-file`` accepts and that reproduces the node."""

from __future__ import annotations

from pathlib import Path
from typing import Any

import pytest
import rclpy
import yaml
from rclpy.context import Context
from rclpy.parameter import Parameter

from mocap_bridge.node import PARAMS, MocapBridgeNode

pytestmark = pytest.mark.dds


def _dump(node: MocapBridgeNode) -> dict[str, Any]:
    """What ``ros2 param dump /mocap_bridge`` prints, built with ros2param's own pieces."""
    api = pytest.importorskip("ros2param.api")
    dump = pytest.importorskip("ros2param.verb.dump")
    verb = dump.DumpVerb()
    out: dict[str, Any] = {}
    names = sorted(node._parameters)
    for name, prm in zip(names, node.get_parameters(names), strict=True):
        verb.insert_dict(out, name, api.get_value(parameter_value=prm.get_parameter_value()))
    return {"/mocap_bridge": {"ros__parameters": out}}


def test_dump_is_a_params_file(
    rclpy_context: Any, ros_domain_id: int, free_udp_port: int, tmp_path: Path
) -> None:
    node = MocapBridgeNode(
        context=rclpy_context,
        parameter_overrides=[
            Parameter("command_port", value=free_udp_port),
            Parameter("rigid_bodies", value=["robot"]),
            Parameter("up_axis", value="z_up"),
        ],
    )
    try:
        for p in PARAMS:  # every parameter declared, with its description and range
            d = node.describe_parameter(p.name)
            assert d.description == p.description and d.read_only == p.read_only
        assert node.get_parameter("allowed_senders").type_ == Parameter.Type.STRING_ARRAY
        dumped = _dump(node)
        before = {n: node.get_parameter(n).value for n in node._parameters}
    finally:
        node.destroy_node()
    path = tmp_path / "dump.yaml"
    path.write_text(yaml.dump(dumped, default_flow_style=False))  # as ros2 param dump prints
    ctx = Context()
    rclpy.init(
        context=ctx, domain_id=ros_domain_id, args=["--ros-args", "--params-file", str(path)]
    )
    try:
        again = MocapBridgeNode(context=ctx)
        try:
            after = {n: again.get_parameter(n).value for n in again._parameters}
        finally:
            again.destroy_node()
    finally:
        ctx.try_shutdown()
    plain = {
        k: list(v) if not isinstance(v, str | bool | int | float) else v for k, v in after.items()
    }
    assert plain == {
        k: list(v) if not isinstance(v, str | bool | int | float) else v for k, v in before.items()
    }
    assert after["up_axis"] == "z_up" and list(after["rigid_bodies"]) == ["robot"]
