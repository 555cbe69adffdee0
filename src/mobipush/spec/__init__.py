"""What a user describes, without a simulator: objects (:mod:`~mobipush.spec.objects`), robots (their geometry,
limits and kinematics, :mod:`~mobipush.spec.robot`; the named and parsed specs, :mod:`~mobipush.spec.robots`) and
scenes (:mod:`~mobipush.spec.scenes`)."""
