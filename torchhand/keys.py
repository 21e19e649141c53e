"""Every tensordict key that torchhand reads or writes.

One vocabulary for the library, the tests and the docs. Base-env observations
come first, then the keys written by tasks and transforms.
"""

# Observations of the base env (torchhand.envs.make_base_env).
TOUCH = "touch"  # [92] touch sensor readings (continuous, boolean or log(1+x))
OBJECT_POSE = "object_pose"  # [7] position xyz (m, world), quaternion wxyz
OBJECT_VEL = "object_vel"  # [6] linear (m/s, world), angular (rad/s, body frame; MuJoCo free joint)
JOINT_POS = "joint_pos"  # [24] hand joint angles (rad)
JOINT_VEL = "joint_vel"  # [24] hand joint velocities (rad/s)
ACTUATOR_POS = "actuator_pos"  # [20] angles of the actuated joints in action units ([-1, 1] = ctrl range)
REST_CTRL = "rest_ctrl"  # [20] control the env applied while settling at reset, in action units
SIM_RESET = "sim_reset"  # [1] bool: the physics went unstable (NaN/Inf) this step; the hand was restarted

# Standard TorchRL entries.
ACTION = "action"
REWARD = "reward"
DONE = "done"
TERMINATED = "terminated"
TRUNCATED = "truncated"
STEP_COUNT = "step_count"
EPISODE_REWARD = "episode_reward"

# Written by tasks (torchhand.tasks).
REWARD_TERMS = "reward_terms"  # nested: (REWARD_TERMS, <term name>) -> unweighted term value
DROPPED = "dropped"  # [1] bool, the object fell off the hand this step
N_ORIENTATIONS = "n_orientations"  # explore metric: distinct orientations reached this episode
N_GOALS = "n_goals"  # rotate metric: goals reached this episode
OFF_PALM = "off_palm"  # lift metric: no palm sensor touched at this step
GOAL_QUAT = "goal_quat"  # [4] rotate goal orientation, wxyz
GOAL_REL_QUAT = "goal_rel_quat"  # [4] the rotation from the object to the goal, world frame, w >= 0 (GoalRelative)
GOAL_ERROR = "goal_error"  # [2] sin, cos of the signed error to the goal about the task's axis (GoalRelative)
WRIST_TARGET = "wrist_target"  # [2] stabilize: the wrist targets the task drives, in action units
TASK_STATE = "task_state"  # nested: (TASK_STATE, <name>) -> the episode state a task carries from step to step

# Written by transforms (torchhand.transforms).
STATE = "state"  # concatenated policy input (StateConcat)
ACTOR_STATE = "actor_state"  # the entries of state the actor alone reads (StateSelect; env.actor_obs): an asymmetric actor-critic
TOUCH_PREV = "touch_prev"  # touch one step back (StateConcat)
CTRL_TARGET = "ctrl_target"  # the targets DeltaActionClip integrates (its inner action units)
SYNERGY_POS = "synergy_pos"  # actuator positions expressed in synergy coordinates (SynergyProjection)
APPLIED_ACTION = "applied_action"  # [20] the absolute targets the base env received this step (AppliedAction)
JOINT_POS_HISTORY = "joint_pos_history"  # [24 k] joint angles of the last k steps, oldest first, now last (make_env joint_history)

# Hindsight relabelling (torchhand.training.her).
ACHIEVED_GOAL = "achieved_goal"  # [4] the object's orientation after the step: the goal it achieved
SEGMENT_END = "segment_end"  # [1] bool: an episode end, or the last step of a hand's collector batch (HER's boundaries)
RELABEL_WEIGHTS = "relabel_weights"  # [k] the weights of the task's k relabelled terms when the step was collected

# The forward model (torchhand.models.forward_model).
LATENT = "latent"  # [d] the encoder's tanh bottleneck: what the policy sees with fm=on
LATENT_STATE = "latent_state"  # [d + state] the code beside the state (fm.inputs=latent+state)
PRED_TOUCH = "pred_touch"  # [92] predicted next touch
PRED_POSE = "pred_pose"  # [7] predicted next object pose
PRED_CONTACT = "pred_contact"  # [92] logits of "this sensor touches next step" (the contact head)
PRED_LOG_TOUCH = "pred_log_touch"  # [92] predicted log of the next reading where it touches (the contact head)

# Transition datasets (torchhand.data): one row per env step, s_t, a_t and what followed.
NEXT_TOUCH = "next_touch"  # [92] touch at t+1
NEXT_POSE = "next_pose"  # [7] object pose at t+1
POLICY_ACTION = "policy_action"  # [k] the policy's own action (synergy / delta coordinates)
OBJECT_ID = "object_id"  # [] int8 index into torchhand.envs.constants.OBJECTS
TASK_ID = "task_id"  # [] int8 index into the dataset's task list (metadata)


def reward_term(name: str) -> tuple[str, str]:
    """Nested key under which a task writes the unweighted reward term ``name``.

    Examples:
        >>> reward_term("novelty")
        ('reward_terms', 'novelty')
    """
    return (REWARD_TERMS, name)
