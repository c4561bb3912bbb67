"""An independent MuJoCo simulation of Ito's caster board (docs/MUJOCO.md)."""
