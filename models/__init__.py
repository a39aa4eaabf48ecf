"""MuJoCo models of the T2 Snake-3 robot and its terrain, built from parameters with MjSpec."""
