"""Reads a node's declared parameters with rclpy's parameter client, as `ros2 param dump` would.

    param_probe.py --node /simulator [--node /controller ...] [--timeout 15]
                   [--raw-get NAME ...] [--set NAME=JSON ...]

For each node: `AsyncParameterClient.wait_for_services`, `list_parameters`, then
`get_parameters`, `get_parameter_types` and `describe_parameters` for every listed name. With
--raw-get it also calls the node's `get_parameters` service directly
(rcl_interfaces/srv/GetParameters), without the client class. With --set it then asks the node
to set NAME to the JSON value (typed as rclpy infers it, e.g. 99 an integer) with
`set_parameters`, reports each result, asks for all of them at once with
`set_parameters_atomically`, and reads the names again. Prints one RESULT line:
    {"/simulator": {"names": [...], "values": {name: value}, "types": {name: type code},
                    "value_types": {name: type code of the value},
                    "descriptors": {name: {"type": code, "description": str, "read_only": bool,
                                           "additional_constraints": str,
                                           "integer_range": [[from, to, step]],
                                           "floating_point_range": [[from, to, step]]}},
                    "raw": {name: value},
                    "set": {name: {"successful": bool, "reason": str}},
                    "set_atomically": {"successful": bool, "reason": str},
                    "after_set": {name: value}, "error": null}, ...}
"""

import argparse
import json
import time

import rclpy
from rcl_interfaces.msg import ParameterType
from rcl_interfaces.srv import GetParameters
from rclpy.parameter import Parameter
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter_client import AsyncParameterClient

import kohonav_rt as rt


def value_of(pv):
    """rcl_interfaces/ParameterValue -> plain JSON value."""
    t = pv.type
    if t == ParameterType.PARAMETER_BOOL:
        return pv.bool_value
    if t == ParameterType.PARAMETER_INTEGER:
        return pv.integer_value
    if t == ParameterType.PARAMETER_DOUBLE:
        return pv.double_value
    if t == ParameterType.PARAMETER_STRING:
        return pv.string_value
    if t == ParameterType.PARAMETER_BYTE_ARRAY:
        return list(pv.byte_array_value)
    if t == ParameterType.PARAMETER_BOOL_ARRAY:
        return list(pv.bool_array_value)
    if t == ParameterType.PARAMETER_INTEGER_ARRAY:
        return list(pv.integer_array_value)
    if t == ParameterType.PARAMETER_DOUBLE_ARRAY:
        return list(pv.double_array_value)
    if t == ParameterType.PARAMETER_STRING_ARRAY:
        return list(pv.string_array_value)
    return None


def wait(ex, future, deadline):
    rt.spin_until(ex, future.done, max(0.0, deadline - time.monotonic()), period=0.02)
    if not future.done():
        raise TimeoutError("no answer")
    return future.result()


def probe(node, ex, fq, deadline, raw_names, sets):
    out = {"names": [], "values": {}, "types": {}, "value_types": {}, "descriptors": {},
           "raw": {}, "set": {}, "set_atomically": None, "after_set": {}, "error": None}
    client = AsyncParameterClient(node, fq)
    try:
        if not client.wait_for_services(timeout_sec=max(0.1, deadline - time.monotonic())):
            raise TimeoutError(f"parameter services of {fq} not available")
        names = list(wait(ex, client.list_parameters(), deadline).result.names)
        out["names"] = sorted(names)
        got = wait(ex, client.get_parameters(names), deadline).values
        out["values"] = {n: value_of(v) for n, v in zip(names, got)}
        desc = wait(ex, client.describe_parameters(names), deadline).descriptors
        out["types"] = {d.name: d.type for d in desc}
        out["descriptors"] = {
            d.name: {
                "type": d.type,
                "description": d.description,
                "read_only": d.read_only,
                "additional_constraints": d.additional_constraints,
                "integer_range": [[r.from_value, r.to_value, r.step] for r in d.integer_range],
                "floating_point_range": [
                    [r.from_value, r.to_value, r.step] for r in d.floating_point_range
                ],
            }
            for d in desc
        }
        types = wait(ex, client.get_parameter_types(names), deadline).types
        out["value_types"] = dict(zip(names, types))
        if raw_names:
            cli = node.create_client(GetParameters, f"{fq}/get_parameters")
            if not cli.wait_for_service(timeout_sec=max(0.1, deadline - time.monotonic())):
                raise TimeoutError(f"{fq}/get_parameters not available")
            res = wait(ex, cli.call_async(GetParameters.Request(names=raw_names)), deadline)
            out["raw"] = {n: value_of(v) for n, v in zip(raw_names, res.values)}
        if sets:
            params = [Parameter(n, value=v) for n, v in sets]
            res = wait(ex, client.set_parameters(params), deadline).results
            out["set"] = {
                p.name: {"successful": r.successful, "reason": r.reason}
                for p, r in zip(params, res)
            }
            res = wait(ex, client.set_parameters_atomically(params), deadline).result
            out["set_atomically"] = {"successful": res.successful, "reason": res.reason}
            names = [n for n, _ in sets]
            got = wait(ex, client.get_parameters(names), deadline).values
            out["after_set"] = {n: value_of(v) for n, v in zip(names, got)}
    except Exception as e:
        out["error"] = repr(e)
    return out


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--node", action="append", required=True)
    ap.add_argument("--timeout", type=float, default=15.0)
    ap.add_argument("--raw-get", action="append", default=[])
    ap.add_argument("--set", action="append", default=[], metavar="NAME=JSON")
    args = ap.parse_args()
    sets = []
    for s in args.set:
        name, _, value = s.partition("=")
        sets.append((name, json.loads(value)))

    rt.init()
    node = rclpy.create_node("param_probe")
    ex = SingleThreadedExecutor()
    ex.add_node(node)
    deadline = time.monotonic() + args.timeout
    rt.emit({fq: probe(node, ex, fq, deadline, args.raw_get, sets) for fq in args.node})
    node.destroy_node()
    rclpy.shutdown()


if __name__ == "__main__":
    main()
