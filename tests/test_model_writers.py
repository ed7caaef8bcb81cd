"""The model writers: MJCF through mujoco.MjSpec (jointlab.arm.mjcf, jointlab.arm.iiwa), URDF through
xml.etree.ElementTree (jointlab.arm.urdf). The compiled MuJoCo model holds the parameters exactly,
the written text (MuJoCo's 6-digit writer, every number put back at full precision from the compiled
model) reads back to the very numbers the spec compiled to, and Pinocchio's model of the URDF has
MuJoCo's M(q) and bias."""

from __future__ import annotations

import xml.etree.ElementTree as ET

import mujoco
import numpy as np
import pytest
from numpy.testing import assert_allclose, assert_array_equal

from jointlab.arm import iiwa, mjcf
from jointlab.arm.mjcf import TIMESTEP, arm_mjcf, arm_spec, mjcf_text
from jointlab.arm.params import ArmParams, perturb
from jointlab.arm.urdf import arm_urdf, drives_from_urdf, params_from_urdf
from jointlab.errors import ModelError
from jointlab.model.pinocchio_model import ControllerModel
from jointlab.plant import realism
from jointlab.plant.mujoco_plant import Plant
from jointlab.plant.options import Payload, PlantOptions

#: Agreement of Pinocchio and MuJoCo on M(q) and the bias, relative to the largest entry.
ENGINE_RTOL = 1e-12


def _awkward_params() -> ArmParams:
    """Values that need all 17 significant digits (a 6-digit writer would change every one)."""
    third = 1.0 / 3.0
    return ArmParams(masses=(10 * third, 7 * third), lengths=(0.1 + 0.2, 0.7 + third), com_offsets=(0.1 * third, 0.2 + third),
                     inertias=(third / 7, 2 * third / 11), gear_ratios=(4 + third, 100 * third),
                     viscous_friction=(third, 0.1 + 0.2), rotor_inertias=(third / 1000, 1e-2 / 3), gravity=9.81 + third)


ARMS = [ArmParams(), perturb(ArmParams(), 0.3, 1), perturb(ArmParams(), 0.3, 5, per_link=True), ArmParams.planar(3),
        ArmParams.planar(7, gear_ratios=(100.0,) * 7), _awkward_params()]
IDS = ["nominal", "perturbed", "perturbed-per-link", "chain3", "chain7", "awkward"]


def _numeric_fields(model: mujoco.MjModel) -> dict[str, bytes]:
    """Every array and number of a compiled model (and of opt, vis, stat), as raw bytes."""
    out = {}
    for owner, prefix in ((model, ""), (model.opt, "opt."), (model.stat, "stat."), (model.vis.global_, "vis.global."),
                          (model.vis.headlight, "vis.headlight.")):
        for name in dir(owner):
            if name.startswith("_"):
                continue
            value = getattr(owner, name)
            if isinstance(value, (np.ndarray, int, float)) and not isinstance(value, bool):
                out[prefix + name] = np.asarray(value).tobytes()
    return out


# --- MJCF: the compiled model holds the parameters --------------------------------------------------
@pytest.mark.parametrize("p", ARMS, ids=IDS)
def test_spec_compiles_to_the_params(p: ArmParams) -> None:
    model = arm_spec(p).compile()
    n = p.n
    kr, jm, fv = (np.asarray(v) for v in (p.gear_ratios, p.rotor_inertias, p.viscous_friction))
    assert model.nv == model.nu == n and model.ngeom == 2 + 2 * n
    assert model.opt.timestep == TIMESTEP and model.opt.integrator == mujoco.mjtIntegrator.mjINT_EULER
    assert_array_equal(model.opt.gravity, [0.0, 0.0, -p.gravity])
    assert_array_equal(model.body_mass[1:], p.masses)
    assert_array_equal(model.body_inertia[1:], np.column_stack([np.asarray(p.inertias) * 1e-3, p.inertias, p.inertias]))
    assert_array_equal(model.body_ipos[1:], np.column_stack([p.com_offsets, np.zeros(n), np.zeros(n)]))
    assert_array_equal(model.body_pos[1:, 0], (0.0,) + p.lengths[:-1])
    assert_array_equal(model.jnt_axis, np.tile([0.0, -1.0, 0.0], (n, 1)))
    assert_array_equal(model.actuator_gear[:, 0], kr)  # gear = K_r
    assert_array_equal(model.actuator_gear[:, 1:], 0.0)
    assert_array_equal(model.actuator_gainprm[:, 0], 1.0)  # a motor: force = ctrl
    assert_array_equal(model.actuator_biasprm, 0.0)
    assert_allclose(model.dof_armature, kr**2 * jm, rtol=1e-15)  # armature = K_r² J_m
    assert_array_equal(model.dof_damping, fv)  # damping = F_v
    assert_array_equal(model.dof_frictionloss, 0.0)
    assert (model.geom_contype == 0).all() and (model.geom_conaffinity == 0).all()


@pytest.mark.parametrize("p", ARMS, ids=IDS)
def test_written_mjcf_reads_back_to_the_same_numbers(p: ArmParams) -> None:
    from_spec = _numeric_fields(arm_spec(p).compile())
    from_text = _numeric_fields(mujoco.MjModel.from_xml_string(arm_mjcf(p)))
    assert from_spec.keys() == from_text.keys() and len(from_spec) > 300
    changed = [name for name in from_spec if from_spec[name] != from_text[name]]
    assert not changed, changed


def test_iiwa_spec_compiles_to_the_table_and_the_drives() -> None:
    model = iiwa.iiwa_spec().compile()
    assert_array_equal(model.body_mass[1:], [b.mass for b in iiwa.BODIES])
    assert_array_equal(model.body_inertia[1:], [b.inertia for b in iiwa.BODIES])
    assert_array_equal(model.body_ipos[1:], [b.com for b in iiwa.BODIES])
    assert_array_equal(model.jnt_range, [(-b.joint_range, b.joint_range) for b in iiwa.BODIES[1:]])
    assert_array_equal(model.actuator_gear[:, 0], iiwa.GEAR_RATIOS)
    assert_allclose(model.dof_armature, np.asarray(iiwa.GEAR_RATIOS) ** 2 * iiwa.ROTOR_INERTIAS, rtol=1e-15)
    assert_array_equal(model.dof_damping, iiwa.VISCOUS_FRICTION)
    for body, row in zip(model.body_quat[1:], iiwa.BODIES):  # the table's quaternions, normalized
        assert_allclose(body, np.asarray(row.quat, float) / np.linalg.norm(row.quat), rtol=0, atol=1e-16)
    text = _numeric_fields(mujoco.MjModel.from_xml_string(iiwa.iiwa_mjcf()))
    assert text == _numeric_fields(model)


def test_mjcf_text_leaves_mujocos_own_precision_alone() -> None:
    spec = mujoco.MjSpec()
    spec.worldbody.add_body(name="b", pos=[1 / 3, 0, 0]).add_geom(size=[0.1, 0, 0])
    before = spec.to_xml()
    assert 'pos="0.333333 0 0"' in before  # MuJoCo's writer: 6 significant digits
    assert 'pos="0.3333333333333333 0 0"' in mjcf_text(spec)  # jointlab's: every digit
    assert spec.to_xml() == before  # and MuJoCo's own writer is as it was


def test_a_writer_that_loses_digits_is_refused(monkeypatch) -> None:
    monkeypatch.setattr(mjcf, "_restore_digits", lambda text, spec, model: text)  # MuJoCo's 6 digits as they are
    with pytest.raises(ModelError, match=r"wrote numbers that read back changed: \[.*'body_mass'"):
        mjcf_text(arm_spec(_awkward_params()))
    with pytest.raises(ModelError, match=r"'body_inertia'"):  # even the nominal arm's m l²/12 = 0.8333...
        mjcf_text(arm_spec(ArmParams()))


#: Every realism option that edits the spec, with values that need all 17 digits.
_AWKWARD_PLANTS = {
    "dry friction": PlantOptions(coulomb=(1 / 3, 2 / 7)),
    "payload": PlantOptions(payload=Payload(5 / 3, (0.1 / 3, 0.0, 0.2 / 7))),
    "elastic": PlantOptions(joint_stiffness=(1e5 / 3, 1e4 / 7), joint_damping=(1 / 3, 2 / 11)),
    "everything": PlantOptions(coulomb=(1 / 3, 2 / 7), payload=Payload(5 / 3), joint_stiffness=(1e5 / 3, 1e4 / 7),
                               control_period=1e-3 / 3, substeps=3),
}


@pytest.mark.parametrize("options", _AWKWARD_PLANTS.values(), ids=_AWKWARD_PLANTS.keys())
def test_a_plant_with_realism_is_written_exactly(options: PlantOptions) -> None:
    plant = Plant.from_params(_awkward_params(), options=options)  # rotor bodies, tendons, a payload
    spec = arm_spec(_awkward_params())
    options.apply(spec)
    realism.apply(spec, options)
    assert _numeric_fields(mujoco.MjModel.from_xml_string(plant.xml)) == _numeric_fields(spec.compile())
    assert plant.xml == mjcf_text(mujoco.MjSpec.from_string(plant.xml))  # the text is a fixed point


#: A user's file: unnamed bodies and geoms (placed by order), a tiny entry MuJoCo's writer prints as
#: 0, a quaternion to normalize, float rgba, a fixed tendon, a light and a camera.
_USER_FILE = """<mujoco model="user">
  <option timestep="0.0003333333333333333" gravity="0 0.1111111111111111 -9.812345678901234"/>
  <worldbody>
    <light pos="0.1111111111111111 0 3" dir="0 0.3333333333333333 -1"/>
    <camera pos="1e-17 -2.718281828459045 1" xyaxes="1 0 0 0 0.7 0.7"/>
    <body pos="1e-17 0 1.0000000000000002" quat="1 0.3333333333333333 0 0">
      <joint type="hinge" axis="0 -1 0" damping="0.3333333333333333" armature="0.14285714285714285"/>
      <geom type="capsule" fromto="0 0 0 0.7071067811865476 0 0" size="0.012345678901234" rgba="0.3333333 0.1 0.2 1"/>
      <body pos="0.7071067811865476 0 0">
        <joint name="b" type="hinge" axis="0 -1 0"/>
        <geom type="sphere" size="0.0999999999" mass="1.2345678901234567"/>
      </body>
    </body>
  </worldbody>
  <tendon><fixed stiffness="333.3333333333333"><joint joint="b" coef="0.7777777777777778"/></fixed></tendon>
  <actuator><motor joint="b" gear="3.3333333333333335"/></actuator>
</mujoco>"""


def test_a_users_file_is_written_exactly() -> None:
    spec = mujoco.MjSpec.from_string(_USER_FILE)
    assert 'damping="0.333333"' in spec.to_xml()  # MuJoCo's writer alone loses digits
    text = mjcf_text(spec)  # raises ModelError unless every compiled number reads back bit for bit
    assert 'damping="0.3333333333333333"' in text and 'mass="1.2345678901234567"' in text  # the geom's, from the spec
    expected = _numeric_fields(mujoco.MjModel.from_xml_string(_USER_FILE))
    assert _numeric_fields(mujoco.MjModel.from_xml_string(text)) == expected


def test_a_number_the_writer_cannot_place_is_refused() -> None:
    # A default class's value is written in <default> alone (the joint inherits it): no object to take it from.
    spec = mujoco.MjSpec.from_string('<mujoco><default><joint damping="0.3333333333333333"/></default><worldbody>'
                                     '<body><joint/><geom size="0.1"/></body></worldbody></mujoco>')
    with pytest.raises(ModelError, match=r"wrote numbers that read back changed: \['dof_damping'\]"):
        mjcf_text(spec)


@pytest.mark.parametrize("value, vectors, expected", [
    ("0.333333 0 1", [np.array([1 / 3, 0.0, 1.0])], "0.3333333333333333 0 1"),
    ("0 0.707107", [np.array([-0.0, np.sqrt(0.5)])], "-0 0.7071067811865476"),  # -0.0 kept signed
    ("0 1", [np.array([1e-17, 1.0])], "1e-17 1"),  # the writer's 0 for an entry negligible beside 1
    ("0.333333", [np.array([1 / 3], dtype=np.float32)], "0.33333334"),  # a float field: float's shortest
    ("0.5 1", [np.array([0.5, 1.0, 7.0])], "0.5 1"),  # already exact: left as written
    ("0.333333", [np.array([1 / 3]), np.array([1 / 3 + 1e-12])], None),  # two values fit: not guessed
    ("0.25", [np.array([1 / 3])], None),  # none fits
    ("capsule", [np.array([1.0])], None),  # not numbers
])
def test_exact_text_takes_the_one_vector_that_prints_as_the_digits(value, vectors, expected) -> None:
    assert mjcf._exact_text("pos", value, ([(f"field{i}", v) for i, v in enumerate(vectors)], [])) == expected


def test_exact_text_prefers_the_field_named_as_the_attribute() -> None:
    fields = [("wind", np.zeros(3)), ("gravity", np.array([0.0, 0.0, -0.0]))]  # a gravity of 0 along -z
    assert mjcf._exact_text("gravity", "0 0 0", (fields, [])) == "0 0 -0"
    assert mjcf._exact_text("magnetic", "0 0 0", (fields, [])) is None  # unnamed: two distinct values fit


def test_exact_text_prefers_the_elements_own_field_to_a_derived_one() -> None:
    own, derived = np.array([0.0, 0.9578262852211513]), np.array([0.0, 0.9578262852211515])  # light_dir, light_dir0
    assert mjcf._exact_text("dir", "0 0.957826", ([("direction", own)], [("dir0", derived)])) == "0 0.9578262852211513"
    assert mjcf._exact_text("dir", "0 0.957826", ([], [("dir0", derived)])) == "0 0.9578262852211515"


def test_a_spec_mujoco_rejects_is_a_model_error() -> None:
    spec = arm_spec(ArmParams())
    spec.body("link1").inertia = [1.0, 1.0, 3.0]  # violates A + B >= C
    with pytest.raises(ModelError, match=r"MJCF 'arm2r': MuJoCo rejected the model: .*inertia"):
        mjcf_text(spec)


# --- URDF: ElementTree, read back by Pinocchio and by params_from_urdf -------------------------------
@pytest.mark.parametrize("p", ARMS, ids=IDS)
def test_urdf_has_mujocos_mass_matrix_and_bias(p: ArmParams) -> None:
    plant = Plant.from_params(p)  # MJCF through MjSpec
    model = ControllerModel.from_params(p)  # URDF through ElementTree
    rng = np.random.default_rng(p.n)
    for _ in range(10):
        q, dq = rng.uniform(-np.pi, np.pi, p.n), rng.uniform(-3.0, 3.0, p.n)
        plant.set_state(q, dq)
        m_mj, b_mj = plant.mass_matrix(), plant.bias()
        assert_allclose(model.mass_matrix(q), m_mj, rtol=0, atol=ENGINE_RTOL * np.abs(m_mj).max())
        assert_allclose(model.nonlinear(q, dq) - model.friction(dq), b_mj, rtol=0, atol=ENGINE_RTOL * max(1.0, np.abs(b_mj).max()))


def test_iiwa_urdf_has_mujocos_mass_matrix() -> None:
    model = mujoco.MjModel.from_xml_string(iiwa.iiwa_mjcf())
    data = mujoco.MjData(model)
    text = iiwa.iiwa_urdf()
    cm = ControllerModel.from_robot_urdf(text, drives_from_urdf(text), gravity=iiwa.STANDARD_GRAVITY)
    rng = np.random.default_rng(4)
    limits = np.array([b.joint_range for b in iiwa.BODIES[1:]])
    for _ in range(10):
        q, dq = rng.uniform(-limits, limits), rng.uniform(-2.0, 2.0, 7)
        data.qpos[:], data.qvel[:] = q, dq
        mujoco.mj_forward(model, data)
        m_mj = np.zeros((7, 7))
        mujoco.mj_fullM(model, data, m_mj)
        assert_allclose(cm.mass_matrix(q), m_mj, rtol=0, atol=ENGINE_RTOL * np.abs(m_mj).max())
        bias = cm.nonlinear(q, dq) - cm.friction(dq)
        assert_allclose(bias, data.qfrc_bias, rtol=0, atol=ENGINE_RTOL * np.abs(data.qfrc_bias).max())


@pytest.mark.parametrize("p", ARMS, ids=IDS)
def test_urdf_tree_holds_the_drives_and_reads_back(p: ArmParams) -> None:
    robot = ET.fromstring(arm_urdf(p))
    assert robot.tag == "robot" and robot.get("name") == f"arm{p.n}r"
    assert [j.get("name") for j in robot.iter("joint") if j.get("type") == "revolute"] == [f"j{i + 1}" for i in range(p.n)]
    gears = [float(a.findtext("mechanicalReduction")) for a in robot.iter("actuator")]
    rotors = [float(a.findtext("rotorInertia")) for a in robot.iter("actuator")]
    damping = [float(d.get("damping")) for d in robot.iter("dynamics")]
    assert (gears, rotors, damping) == (list(p.gear_ratios), list(p.rotor_inertias), list(p.viscous_friction))
    assert params_from_urdf(arm_urdf(p), gravity=p.gravity) == p


#: A planar-arm URDF in the layout jointlab wrote before the ElementTree writer (one link).
_PREVIOUS_LAYOUT = """<?xml version="1.0"?>
<robot name="arm1r">
  <link name="base"/>
  <link name="link1">
    <inertial>
      <origin xyz="0.4 0 0" rpy="0 0 0"/>
      <mass value="2.5"/>
      <inertia ixx="0.0001" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/>
    </inertial>
  </link>
  <joint name="j1" type="revolute">
    <parent link="base"/>
    <child link="link1"/>
    <origin xyz="0 0 0" rpy="0 0 0"/>
    <axis xyz="0 -1 0"/>
    <limit lower="-1000.0" upper="1000.0" effort="1000000000.0" velocity="1000000000.0"/>
    <dynamics damping="0.5" friction="0"/>
  </joint>
  <link name="tip"/>
  <joint name="tip_fixed" type="fixed">
    <parent link="link1"/>
    <child link="tip"/>
    <origin xyz="0.8 0 0" rpy="0 0 0"/>
  </joint>
  <transmission name="drive1">
    <type>transmission_interface/SimpleTransmission</type>
    <joint name="j1"><hardwareInterface>EffortJointInterface</hardwareInterface></joint>
    <actuator name="m1">
      <mechanicalReduction>50.0</mechanicalReduction>
      <rotorInertia>0.0002</rotorInertia>
    </actuator>
  </transmission>
</robot>
"""


def test_params_from_urdf_reads_the_previous_layout() -> None:
    p = params_from_urdf(_PREVIOUS_LAYOUT)
    expected = ArmParams(masses=(2.5,), lengths=(0.8,), com_offsets=(0.4,), inertias=(0.1,), gear_ratios=(50.0,),
                         viscous_friction=(0.5,), rotor_inertias=(0.0002,))
    assert p == expected
    assert params_from_urdf(arm_urdf(p)) == p  # and the new layout carries the same values
