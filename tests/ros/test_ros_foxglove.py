"""The live view (rollnoise_ros/nodes/foxglove.py) with a real client: node runs the npm
@foxglove/ws-protocol 0.8 client (tests/ros/js), which connects to the foxglove node over the
subprotocol foxglove.sdk.v1, lists the advertised channels and subscribes to each; every
message it decoded is, byte for byte, one the recorder wrote to its bag from the same stream."""

import base64
import json
import shutil
import signal
import socket
import subprocess
from pathlib import Path

import pytest
import ros_helpers as H

JS = Path(__file__).resolve().parent / "js"
N_PER_TOPIC = 5


def _free_port() -> int:
    with socket.socket() as s:
        s.bind(("127.0.0.1", 0))
        return s.getsockname()[1]


@pytest.mark.skipif(shutil.which("node") is None, reason="node is not installed (the client runs with node)")
@pytest.mark.skipif(
    not (JS / "node_modules" / "@foxglove" / "ws-protocol").is_dir(),
    reason="the npm client is not installed: make setup runs npm ci in tests/ros/js",
)
def test_a_foxglove_client_gets_every_channel_bit_for_bit_as_recorded(tmp_path, procs):
    from rollnoise_ros import topics as T
    from rollnoise_ros.bag import open_bag
    from rollnoise_ros.nodes.foxglove import SUBPROTOCOL

    port = _free_port()
    chunk_topics = [T.absolute(c.topic) for c in T.channels(1)]
    fox = procs.start(H.node_cmd("foxglove", port=port, discover_period=0.2), "foxglove")
    fox.wait_for(rf"serving ws://127\.0\.0\.1:{port}", 30)
    bag = tmp_path / "bag"
    rec = procs.start(
        H.node_cmd("record", output=str(bag), topics=[*chunk_topics, T.TF_TOPIC], discover_period=0.2),
        "record",
    )
    rec.wait_for("recording to", 30)
    out = tmp_path / "client.json"
    client = subprocess.Popen(
        ["node", str(JS / "fox_client.mjs"), f"ws://127.0.0.1:{port}", SUBPROTOCOL, str(N_PER_TOPIC), "60000",
         str(out), ",".join([*chunk_topics, T.TF_TOPIC])],
        cwd=JS, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
    )  # fmt: skip
    try:
        assert client.stdout.readline().strip() == "open"  # connected before the stream starts
        sim = procs.start(
            H.node_cmd(
                "simulator",
                duration_s=4.0,
                pacing="realtime",
                wait_for_subscribers=2,  # the recorder and the live view on every chunk topic
                wait_for_tf_subscribers=2,
            ),
            "simulator",
        )
        assert sim.wait(120) == 0, sim.output()
        assert client.wait(90) == 0, client.stdout.read()
    finally:
        if client.poll() is None:
            client.kill()
    for p in (rec, fox):
        p.signal(signal.SIGINT)
        assert p.wait(30) == 0, p.output()
    doc = json.loads(out.read_text())
    assert doc["error"] is None
    advertised = {c["topic"]: c for c in doc["channels"]}
    for t in chunk_topics:  # ros2msg schema and CDR, so a viewer decodes fields by name
        c = advertised[t]
        assert (c["encoding"], c["schemaName"], c["schemaEncoding"]) == (
            "cdr",
            "rollnoise_interfaces/msg/VibrationChunk",
            "ros2msg",
        )
        assert "float64[] data" in c["schema"]
    assert advertised[T.TF_TOPIC]["schemaName"] == "tf2_msgs/msg/TFMessage"
    recorded = {t: set() for t in [*chunk_topics, T.TF_TOPIC]}
    for m in open_bag(bag).messages():
        recorded[m.topic].add(m.data)
    for t in [*chunk_topics, T.TF_TOPIC]:
        got = [base64.b64decode(x) for x in doc["messages"][t]]
        assert len(got) == N_PER_TOPIC, (t, doc["counts"], doc["retried"], fox.output()[-3000:])
        assert all(g in recorded[t] for g in got), t  # the same bytes the recorder wrote
    summary = fox.output()
    assert "foxglove: served" in summary
