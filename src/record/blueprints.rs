//! The layout each recording opens in (a rerun blueprint sent with it), designed for its
//! question: how did the human teach (demo), how close is each DMP to its demonstration (fit),
//! is the net learning (train), and where and why did trials fail (run).

use rerun::blueprint::{
    BarChartView, Blueprint, ContainerLike, Grid, Horizontal, Spatial2DView, Spatial3DView, Tabs,
    TextDocumentView, TextLogView, TimePanel, TimeSeriesView, Vertical,
};

/// `demo.rrd`: the cell in 3D (arm, part, the human's force and hand, waypoints, tool path)
/// beside the human's force over time, on the simulation clock.
pub fn demo() -> Blueprint {
    Blueprint::new(
        Horizontal::new([
            Spatial3DView::new("cell").with_origin("/world").into(),
            TimeSeriesView::new("the human's force (N)")
                .with_origin("/plots")
                .into(),
        ])
        .with_column_shares([2.0, 1.0]),
    )
    .with_time_panel(TimePanel::new().with_timeline("sim_time"))
}

/// `fit.rrd`: one plot per joint with its demonstration and its DMP overlaid, beside the two
/// tool paths in the cell.
pub fn fit(joints: &[String]) -> Blueprint {
    let plots: Vec<ContainerLike> = joints
        .iter()
        .map(|j| {
            TimeSeriesView::new(format!("{j}: demonstration and DMP (rad)"))
                .with_origin(format!("/joints/{j}"))
                .into()
        })
        .collect();
    let columns = if joints.len() > 4 { 2 } else { 1 };
    let paths = Spatial3DView::new("tool path: demonstration (grey) and DMP (orange)")
        .with_origin("/world");
    Blueprint::new(
        Horizontal::new([
            Grid::new(plots).with_grid_columns(columns).into(),
            paths.into(),
        ])
        .with_column_shares([2.0, 1.0]),
    )
    .with_time_panel(TimePanel::new().with_timeline("sim_time"))
}

/// `train.rrd`: the loss per step and per epoch, the validation accuracy, and the validation
/// images with their keypoints beside a legend.
pub fn train(validation_images: usize) -> Blueprint {
    let images: Vec<ContainerLike> = (0..validation_images)
        .map(|n| {
            Spatial2DView::new(format!("validation image {n}"))
                .with_origin(format!("/val/{n}/image"))
                .into()
        })
        .collect();
    let curves = Vertical::new([
        TimeSeriesView::new("training loss")
            .with_origin("/train")
            .into(),
        TimeSeriesView::new("validation ADD-S accuracy")
            .with_origin("/val")
            .with_contents(["/val/add_s_accuracy"])
            .into(),
    ]);
    let pictures = Vertical::new([
        Grid::new(images).with_grid_columns(3).into(),
        TextDocumentView::new("legend")
            .with_origin("/legend")
            .into(),
    ])
    .with_row_shares([6.0, 1.0]);
    Blueprint::new(Horizontal::new([curves.into(), pictures.into()]))
        .with_time_panel(TimePanel::new().with_timeline("step"))
}

/// `run.rrd`: the cell in 3D with the current trial's camera image, the run's plots (outcome
/// over the tray, pose error, cycle time; per trial, the success rate, the pose error and the
/// cycle time each beside the line it is judged against) and the outcomes, on the `trial`
/// timeline.
pub fn run() -> Blueprint {
    let plots = Tabs::new([
        Spatial2DView::new("outcome over the tray (mm, y up)")
            .with_origin("/plots/outcome_over_tray")
            .into(),
        Spatial2DView::new("outcome over yaw (degrees) and distance (mm)")
            .with_origin("/plots/outcome_over_yaw")
            .into(),
        Spatial2DView::new("pose error: position (mm) and rotation (degrees)")
            .with_origin("/plots/pose_error")
            .into(),
        BarChartView::new("cycle time (s): passed, failed")
            .with_origin("/plots/cycle_time")
            .into(),
        TimeSeriesView::new("success rate so far, beside the gate's minimum")
            .with_origin("/summary/success")
            .into(),
        TimeSeriesView::new("pose error (mm), beside 10 % of the part's diameter")
            .with_origin("/summary/pose_error")
            .into(),
        TimeSeriesView::new("cycle time (s), beside the gate's maximum mean")
            .with_origin("/summary/cycle_time")
            .into(),
    ]);
    let right = Vertical::new([
        Spatial2DView::new("cell camera: true (green) and estimated (orange) model points")
            .with_origin(format!("/{}", super::rrd_scene::CAMERA))
            .into(),
        plots.into(),
        TextLogView::new("outcomes").with_origin("/outcomes").into(),
    ])
    .with_row_shares([3.0, 3.0, 1.5]);
    Blueprint::new(Horizontal::new([
        Spatial3DView::new("cell").with_origin("/world").into(),
        right.into(),
    ]))
    .with_time_panel(TimePanel::new().with_timeline("trial"))
}
