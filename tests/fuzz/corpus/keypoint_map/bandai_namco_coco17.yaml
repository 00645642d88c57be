# COCO_17 keypoints on the 22-joint skeleton of the Bandai Namco Research Motion
# Dataset (joint_Root > Hips > ...; units cm). Limb keypoints sit on joint centres
# (a detector's shoulder is the origin of UpperArm_*, elbow LowerArm_*, wrist Hand_*,
# hip UpperLeg_*, knee LowerLeg_*, ankle Foot_*). Face, neck, mid-hip, toe and heel
# points sit on no joint: offsets in cm in the joint's frame (Head: +X up the head,
# +Y forward, +Z to the left), measured on the rest of the skeleton and adult head
# proportions; they get lower weights. Override any entry for a detector that
# places a keypoint differently.
layout: COCO_17
skeleton_units: cm
keypoints:
  nose: {joint: Head, offset: [4, 11, 0], weight: 0.5}
  left_eye: {joint: Head, offset: [7, 9, 3.2], weight: 0.5}
  right_eye: {joint: Head, offset: [7, 9, -3.2], weight: 0.5}
  left_ear: {joint: Head, offset: [5, 0, 7.5], weight: 0.5}
  right_ear: {joint: Head, offset: [5, 0, -7.5], weight: 0.5}
  left_shoulder: {joint: UpperArm_L}
  right_shoulder: {joint: UpperArm_R}
  left_elbow: {joint: LowerArm_L}
  right_elbow: {joint: LowerArm_R}
  left_wrist: {joint: Hand_L}
  right_wrist: {joint: Hand_R}
  left_hip: {joint: UpperLeg_L}
  right_hip: {joint: UpperLeg_R}
  left_knee: {joint: LowerLeg_L}
  right_knee: {joint: LowerLeg_R}
  left_ankle: {joint: Foot_L}
  right_ankle: {joint: Foot_R}
