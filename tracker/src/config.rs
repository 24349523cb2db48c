//! Tracking hyperparameters (paper appendix F, table "Loss weights for the tracking module").

/// Reduce-on-plateau schedule. The paper names the schedule but not its parameters; these are
/// PyTorch's `ReduceLROnPlateau` defaults (mode min, relative threshold), which the authors'
/// PyTorch tracker would have had unless set otherwise.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlateauConfig {
    /// Learning rates are multiplied by this on a plateau.
    pub factor: f64,
    /// Steps without relative improvement of the best loss by `threshold` before reducing.
    pub patience: usize,
    pub threshold: f64,
    pub min_lr: f64,
}

impl Default for PlateauConfig {
    fn default() -> Self {
        PlateauConfig { factor: 0.1, patience: 10, threshold: 1e-4, min_lr: 0.0 }
    }
}

/// Everything the tracker needs besides the images. Units: metres, radians, pixels.
#[derive(Debug, Clone, PartialEq)]
pub struct TrackerConfig {
    /// Points per object (DESIGN.md: 20).
    pub points_per_object: usize,
    /// Points per object on which the objective is evaluated: farthest point sampling continued
    /// past the output points (FPS is prefix-stable, so the first `points_per_object` are the
    /// output). All move by the object's one transform, so correspondence is kept; the extra
    /// points are there because the mask term with only 20 points is minimised by spreading
    /// their projections over the mask rather than by aligning them (8 degrees of tilt for an
    /// 8 mm shift in the synthetic test), and denser points make it a silhouette alignment.
    pub support_points_per_object: usize,
    /// Adam steps per object per frame (appendix F: 200).
    pub steps: usize,
    /// Adam learning rates of translation (m), rotation (Euler angles, rad) and scale offset.
    pub lr_translation: f64,
    pub lr_rotation: f64,
    pub lr_scale: f64,
    /// Units in which the learning rates are read. Adam moves each parameter by about its
    /// learning rate per step whatever the gradient's scale, so the table's rates only mean
    /// something in the units the authors optimised in, which the paper does not state. Read in
    /// metres and radians, 0.04 is a 4 cm / 2.3 degree step for a box that moves about 1 cm
    /// between camera frames, and the optimisation jumps out of the basin in its first steps
    /// (the synthetic test diverged to 0.3 rad). Read in units of 10 cm and 0.1 rad, the box
    /// pushing rates are 4 mm and 0.23 degrees per step: 200 steps with the plateau schedule
    /// still reach several centimetres and tens of degrees.
    pub translation_unit_m: f64,
    pub rotation_unit_rad: f64,
    pub scale_unit: f64,
    /// Optimise a per-axis scale (deformable objects; dense packing).
    pub use_scale: bool,
    pub w_depth: f64,
    /// Unit of the depth term's distances. The paper's weights leave units open. With the mask
    /// term in normalised image coordinates, metres would make the depth term (a few mm of
    /// misfit = 0.00x) smaller than the mask term's noise near the optimum; in millimetres it
    /// leads there, and it is the most precise of the terms (the fused points lie on the
    /// surface to depth quantisation, 1 mm).
    pub depth_unit_m: f64,
    pub w_align: f64,
    pub w_reg_translation: f64,
    pub w_reg_rotation: f64,
    pub w_reg_scale: f64,
    pub w_mask: f64,
    /// Motion regularisation as squared norms. The paper writes `||T||_2`; with its dense-packing
    /// weights (3e3 on T in metres) an unsquared norm has a constant pull of 3e3 per metre,
    /// larger than the whole mask term's gradient, and would freeze every object, so the default
    /// penalises the squared magnitude (a pull proportional to the motion). `false` gives the
    /// paper's literal form.
    pub squared_motion_reg: bool,
    /// Clip of the per-point appearance distance (appendix F: 30, for DINOv2 feature norms).
    pub align_clip: f64,
    /// Mask pixels are subsampled on a grid of this stride (both axes) for the mask term.
    pub mask_stride_px: u32,
    /// A point counts as seen by a camera when its projection lands on its object's mask and
    /// its depth is within this of the measured depth.
    pub visibility_tolerance_m: f32,
    /// Nearest-surface correspondences are re-found every this many steps.
    pub correspondence_every: usize,
    pub adam_beta1: f64,
    pub adam_beta2: f64,
    pub adam_eps: f64,
    pub plateau: PlateauConfig,
}

impl TrackerConfig {
    /// Box pushing column: one rigid box, no scale.
    pub fn box_pushing() -> Self {
        TrackerConfig {
            points_per_object: 20,
            support_points_per_object: 150,
            steps: 200,
            lr_translation: 0.04,
            lr_rotation: 0.04,
            lr_scale: 0.04,
            use_scale: false,
            translation_unit_m: 0.1,
            rotation_unit_rad: 0.1,
            scale_unit: 0.1,
            w_depth: 1.0,
            depth_unit_m: 1e-3,
            w_align: 1.0,
            w_reg_translation: 1e-3,
            w_reg_rotation: 1e-3,
            // "N/A" in the table: no scale is optimised.
            w_reg_scale: 0.0,
            w_mask: 100.0,
            squared_motion_reg: true,
            align_clip: 30.0,
            mask_stride_px: 4,
            visibility_tolerance_m: 0.02,
            correspondence_every: 1,
            adam_beta1: 0.9,
            adam_beta2: 0.999,
            adam_eps: 1e-8,
            plateau: PlateauConfig::default(),
        }
    }

    /// Dense packing column: objects may be deformable, so the per-axis scale is optimised.
    pub fn dense_packing() -> Self {
        TrackerConfig {
            lr_translation: 0.01,
            lr_rotation: 0.1,
            lr_scale: 0.01,
            use_scale: true,
            w_reg_translation: 3e3,
            w_reg_rotation: 1e2,
            w_reg_scale: 3e3,
            w_mask: 15.0,
            ..Self::box_pushing()
        }
    }
}

impl Default for TrackerConfig {
    /// Box pushing: the rigid-object setting.
    fn default() -> Self {
        Self::box_pushing()
    }
}
