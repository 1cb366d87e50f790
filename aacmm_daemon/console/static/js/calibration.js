export const calibrationScreen = { build(section) { section.append("calibration"); } };
