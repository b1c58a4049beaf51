//! The colours every figure draws with: matplotlib's tab10, so groups, agents and
//! series look the same in the simulator's renders and the predictor's plots.

use plotters::style::RGBColor;

/// The robot, its path and goal, and the arena's boundary.
pub const ROBOT: RGBColor = RGBColor(0, 0, 0);
/// Static obstacles: darker than tab10's grey, so a grey group stays apart.
pub const OBSTACLE: RGBColor = RGBColor(90, 90, 90);

/// matplotlib's tab10, in its order.
pub const TAB10: [RGBColor; 10] = [
    RGBColor(31, 119, 180),
    RGBColor(255, 127, 14),
    RGBColor(44, 160, 44),
    RGBColor(214, 39, 40),
    RGBColor(148, 103, 189),
    RGBColor(140, 86, 75),
    RGBColor(227, 119, 194),
    RGBColor(127, 127, 127),
    RGBColor(188, 189, 34),
    RGBColor(23, 190, 207),
];

/// The colour of group, agent or series `index`, cycling through [`TAB10`].
pub fn colour(index: usize) -> RGBColor {
    TAB10[index % TAB10.len()]
}
