"""Export of a reading-only discrete policy as a 256-entry table: the round trip on a real trained model."""

from __future__ import annotations

import json
import re
import shutil
import subprocess

import numpy as np
import pytest

pytest.importorskip("stable_baselines3")

from linefollow_agents.evaluate import load_policy
from linefollow_agents.export import NotExportableError, check_table, export_policy, policy_table
from linefollow_agents.observations import ObservationConfig
from linefollow_agents.train import train
from linefollow_agents.train_config import TrainConfig
from linefollow_env.parameters import default_robot
from linefollow_env.sensors import unpack_reading


@pytest.fixture(scope="module")
def reading_only_dqn(tmp_path_factory):
    """A real DQN that sees only the reading, trained for a few hundred steps."""
    out = tmp_path_factory.mktemp("dqn")
    config = TrainConfig(
        name="dqn_reading_test",
        algo="dqn",
        action_mode="manoeuvre5",
        total_timesteps=600,
        n_envs=4,
        observation=ObservationConfig(),
        algo_kwargs={
            "learning_starts": 100,
            "batch_size": 32,
            "buffer_size": 2000,
            "policy_kwargs": {"net_arch": [16]},
        },
    )
    result = train(config, out, progress=False)
    return load_policy(result.model_path, trust=True), out


def test_table_reproduces_the_policy_for_all_256_readings(reading_only_dqn):
    policy, out = reading_only_dqn
    table = policy_table(policy)
    assert table.shape == (256,) and table.dtype == np.uint8
    check_table(policy, table)  # every reading asked alone
    # ... and against the SB3 model itself, one reading at a time.
    for reading in range(256):
        action, _ = policy.model.predict(unpack_reading(reading).astype(np.float32), deterministic=True)
        assert int(action) == int(table[reading])
    header, record = export_policy(policy, out)
    data = json.loads(record.read_text())
    assert data["actions"] == table.tolist() and data["model_sha256"] == policy.metadata["sha256"]
    body = re.search(r"LF_ACTION\[256\] = \{(.*?)\};", header.read_text(), re.S).group(1)
    numbers = [int(n) for n in re.findall(r"(?<![\w*])\d+(?![\w.*])", re.sub(r"/\*.*?\*/", "", body))]
    assert numbers == table.tolist()


@pytest.mark.skipif(shutil.which("cc") is None, reason="no C compiler")
def test_the_c_header_compiles_and_holds_the_table(reading_only_dqn, tmp_path):
    policy, _ = reading_only_dqn
    header, _ = export_policy(policy, tmp_path)
    source = tmp_path / "main.c"
    source.write_text(
        f'#include <stdio.h>\n#include "{header.name}"\n'
        'int main(void) { for (int r = 0; r < 256; r++) printf("%d ", LF_ACTION[r]); '
        'printf("%f", LF_DUTY[LF_STRAIGHT][0]); return 0; }\n'
    )
    binary = tmp_path / "main"
    subprocess.run(["cc", "-std=c99", "-Wall", "-Werror", "-o", str(binary), str(source)], check=True, cwd=tmp_path)
    printed = subprocess.run([str(binary)], check=True, capture_output=True, text=True).stdout.split()
    assert [int(v) for v in printed[:256]] == policy_table(policy).tolist()
    assert float(printed[256]) == pytest.approx(default_robot().manoeuvres.cruise_duty, abs=1e-6)


def test_policies_with_memory_or_continuous_actions_are_refused(reading_only_dqn):
    policy, _ = reading_only_dqn
    policy.config = ObservationConfig(stack=2)
    try:
        with pytest.raises(NotExportableError, match="no function of 256 readings"):
            policy_table(policy)
        # Rules around the network the C table would not have: refused by name.
        for rules, named in (({"hold_when_lost": True}, "hold_when_lost"), ({"snap_at_edge": True}, "snap_at_edge")):
            policy.config = ObservationConfig(**rules)
            with pytest.raises(NotExportableError, match=rf"rules around its network \({named}\)"):
                policy_table(policy)
    finally:
        policy.config = ObservationConfig()
    action_mode = policy.action_mode
    policy.action_mode = "pwm"
    try:
        with pytest.raises(NotExportableError, match="continuous"):
            policy_table(policy)
    finally:
        policy.action_mode = action_mode
