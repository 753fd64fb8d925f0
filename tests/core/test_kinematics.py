import numpy as np
from hypothesis import given
from hypothesis import strategies as st

from omr_core.kinematics import body_velocity, jacobian, jacobian_pinv, pose_step, wheel_speeds

R, LX, LY = 0.05, 0.20, 0.15
lengths = st.floats(0.01, 2.0)
speeds = st.floats(-10, 10)


@given(lengths, lengths, lengths)
def test_pinv_is_left_inverse(R, lx, ly):
    """eqs. (1)-(2): J⁺J = I₃ for any geometry."""
    assert np.allclose(jacobian_pinv(R, lx, ly) @ jacobian(R, lx, ly), np.eye(3), atol=1e-12)


def test_pinv_matches_moore_penrose():
    """eq. (2): the closed form J⁺ equals (JᵀJ)⁻¹Jᵀ."""
    J = jacobian(R, LX, LY)
    assert np.allclose(jacobian_pinv(R, LX, LY), np.linalg.pinv(J), atol=1e-12)


def test_null_space_is_fighting_mode():
    """method.md §2: d = (1, 1, -1, -1) does not move the robot."""
    assert np.allclose(jacobian_pinv(R, LX, LY) @ np.array([1.0, 1.0, -1.0, -1.0]), 0.0)


def test_wheel_numbering_conventions():
    """method.md §1: strafing left spins 1 and 3 backward; CCW rotation spins 1 and 4 backward."""
    out = np.empty(4)
    wheel_speeds(np.array([0.0, 1.0, 0.0]), R, LX + LY, out)
    assert out[0] < 0 and out[2] < 0 and out[1] > 0 and out[3] > 0
    wheel_speeds(np.array([0.0, 0.0, 1.0]), R, LX + LY, out)
    assert out[0] < 0 and out[3] < 0 and out[1] > 0 and out[2] > 0
    wheel_speeds(np.array([1.0, 0.0, 0.0]), R, LX + LY, out)
    assert np.allclose(out, 1.0 / R)


@given(speeds, speeds, speeds)
def test_kernels_match_matrices(vx, vy, vz):
    """eqs. (1)-(2): the compiled kernels equal J v and J⁺ω, and round-trip."""
    v = np.array([vx, vy, vz])
    w = np.empty(4)
    wheel_speeds(v, R, LX + LY, w)
    assert np.allclose(w, jacobian(R, LX, LY) @ v, atol=1e-9)
    back = np.empty(3)
    body_velocity(w, R, LX + LY, back)
    assert np.allclose(back, v, atol=1e-9)


def test_pose_step_rotates_body_velocity():
    """method.md §2: at θ = 90° a forward body velocity moves the robot along +Y."""
    q = np.array([0.0, 0.0, np.pi / 2])
    pose_step(q, np.array([1.0, 0.0, 0.5]), (np.cos(q[2]), np.sin(q[2])), 0.1)
    assert np.allclose(q, [0.0, 0.1, np.pi / 2 + 0.05], atol=1e-12)
