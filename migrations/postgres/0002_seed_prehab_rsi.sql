-- The built-in `prehab-rsi` catalogue (thesis Table 5.1) and the six advice sets of SPEC §2.
INSERT INTO catalogue_options (catalogue, id, body_group, variant, title, instructions, media_url, builtin, created_at) VALUES
    ('prehab-rsi', 'neck.standing', 'neck', 'standing', 'Neck stretch, standing', 'Slowly tilt your head toward each shoulder, then turn it left and right. Hold each position for a few breaths.', NULL, TRUE, '2026-01-01T00:00:00Z'),
    ('prehab-rsi', 'neck.non_standing', 'neck', 'non_standing', 'Neck stretch, seated or lying', 'Sit tall and slowly tilt your head toward each shoulder, then turn it left and right. Hold each position for a few breaths.', NULL, TRUE, '2026-01-01T00:00:00Z'),
    ('prehab-rsi', 'pecs.standing', 'pecs', 'standing', 'Chest stretch, standing', 'Stand in a doorway, place your forearms on the frame and lean gently forward until you feel a stretch across the chest.', NULL, TRUE, '2026-01-01T00:00:00Z'),
    ('prehab-rsi', 'pecs.non_standing', 'pecs', 'non_standing', 'Chest stretch, seated or lying', 'Sit upright, clasp your hands behind your back and gently squeeze your shoulder blades together, opening the chest.', NULL, TRUE, '2026-01-01T00:00:00Z'),
    ('prehab-rsi', 'traps.standing', 'traps', 'standing', 'Upper back and shoulders stretch, standing', 'Stand tall and roll your shoulders slowly backwards, then shrug them up and let them drop.', NULL, TRUE, '2026-01-01T00:00:00Z'),
    ('prehab-rsi', 'traps.non_standing', 'traps', 'non_standing', 'Upper back and shoulders stretch, seated or lying', 'Sit tall, reach one hand over your head to the opposite ear and gently draw your head sideways; change sides.', NULL, TRUE, '2026-01-01T00:00:00Z'),
    ('prehab-rsi', 'wrists.standing', 'wrists', 'standing', 'Wrists stretch, standing', 'Stand with your arm straight in front, palm up, and gently pull the fingers back with the other hand; then palm down.', NULL, TRUE, '2026-01-01T00:00:00Z'),
    ('prehab-rsi', 'wrists.non_standing', 'wrists', 'non_standing', 'Wrists stretch, seated or lying', 'Rest your forearms on a table and slowly circle your wrists, then stretch the fingers back with the other hand.', NULL, TRUE, '2026-01-01T00:00:00Z'),
    ('prehab-rsi', 'back.standing', 'back', 'standing', 'Lower back stretch, standing', 'Stand with feet hip-width apart, hands on hips, and gently tilt your pelvis forward and back.', NULL, TRUE, '2026-01-01T00:00:00Z'),
    ('prehab-rsi', 'back.non_standing', 'back', 'non_standing', 'Lower back stretch, seated or lying', 'Lie on your back with knees bent and gently rock your pelvis, flattening your lower back to the floor.', NULL, TRUE, '2026-01-01T00:00:00Z'),
    ('prehab-rsi', 'hips.standing', 'hips', 'standing', 'Hips stretch, standing', 'Step one foot back into a small lunge and tuck your pelvis to stretch the front of the hip; change sides.', NULL, TRUE, '2026-01-01T00:00:00Z'),
    ('prehab-rsi', 'hips.non_standing', 'hips', 'non_standing', 'Hips stretch, seated or lying', 'Sit on a chair, cross one ankle over the other knee and lean gently forward; change sides.', NULL, TRUE, '2026-01-01T00:00:00Z'),
    ('prehab-rsi', 'hamstrings.standing', 'hamstrings', 'standing', 'Back of the legs stretch, standing', 'Put one heel on a low step, keep the leg straight and hinge forward at the hips; change sides.', NULL, TRUE, '2026-01-01T00:00:00Z'),
    ('prehab-rsi', 'hamstrings.non_standing', 'hamstrings', 'non_standing', 'Back of the legs stretch, seated or lying', 'Sit on the edge of a chair, stretch one leg out with the heel on the floor and lean forward; change sides.', NULL, TRUE, '2026-01-01T00:00:00Z'),
    ('prehab-rsi', 'toes.standing', 'toes', 'standing', 'Toes and feet stretch, standing', 'Stand facing a wall, place your toes against it with the heel down and lean in to bend the big toe back.', NULL, TRUE, '2026-01-01T00:00:00Z'),
    ('prehab-rsi', 'toes.non_standing', 'toes', 'non_standing', 'Toes and feet stretch, seated or lying', 'Sit with one foot across your knee and gently pull the big toe back toward you; change sides.', NULL, TRUE, '2026-01-01T00:00:00Z');

INSERT INTO advice_sets (key, catalogue, title, advice_text, builtin, created_by, created_at) VALUES
    ('forward_head_posture', 'prehab-rsi', 'Forward head posture', 'Your head tends to drift forward. Stretching your neck helps you hold it over your shoulders.', TRUE, NULL, '2026-01-01T00:00:00Z'),
    ('kyphotic_posture', 'prehab-rsi', 'Kyphotic posture', 'Your upper back rounds forward. Stretching your chest and upper back helps you sit and stand straighter.', TRUE, NULL, '2026-01-01T00:00:00Z'),
    ('wrist_tension', 'prehab-rsi', 'Wrist tension', 'Your wrists carry tension from typing and gripping. Stretching them eases the strain.', TRUE, NULL, '2026-01-01T00:00:00Z'),
    ('pelvic_tilt', 'prehab-rsi', 'Pelvic tilt', 'Your pelvis tilts and loads your lower back. Gentle lower-back stretches help it rest level.', TRUE, NULL, '2026-01-01T00:00:00Z'),
    ('hip_knee_flexion', 'prehab-rsi', 'Hip and knee flexion', 'Long sitting tightens your hips and the backs of your legs. Stretching them helps you stand tall.', TRUE, NULL, '2026-01-01T00:00:00Z'),
    ('limited_hallux_dorsiflexion', 'prehab-rsi', 'Limited big-toe movement', 'Your big toe bends back less than it should. Stretching your toes helps you walk more freely.', TRUE, NULL, '2026-01-01T00:00:00Z');

INSERT INTO advice_set_groups (advice_set, body_group) VALUES
    ('forward_head_posture', 'neck'),
    ('kyphotic_posture', 'pecs'),
    ('kyphotic_posture', 'traps'),
    ('wrist_tension', 'wrists'),
    ('pelvic_tilt', 'back'),
    ('hip_knee_flexion', 'hips'),
    ('hip_knee_flexion', 'hamstrings'),
    ('limited_hallux_dorsiflexion', 'toes');
