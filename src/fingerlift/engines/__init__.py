"""Export a plan to physics engines (MuJoCo, Drake) and replay it there.

:mod:`~fingerlift.engines.scene` turns a plan folder into an engine-neutral scene (the object
extruded along z, the table, two kinematic fingertips, the fingertip trajectory and material,
friction and gravity); :mod:`~fingerlift.engines.mujoco` and :mod:`~fingerlift.engines.drake`
write it in each engine's own format and replay it; :mod:`~fingerlift.engines.compare` sets an
engine replay beside fingerlift's own prediction. The engines are optional extras
(``fingerlift[mujoco]``, ``fingerlift[drake]``), imported only when used
(:func:`~fingerlift.engines.scene.require`).
"""
