//! The network: a fully convolutional ResNet-style encoder (stride 8, dilated last stage) and a
//! decoder with skip connections at strides 4, 2 and 1 (clean-pvnet's 8s/4s/2s design, slimmer
//! so that it trains on two CPU cores). Output: 2 segmentation logits + 2·K vector channels.

use tch::Tensor;
use tch::nn::{self, ModuleT};

/// Architecture parameters, stored in `model.json`.
#[derive(Debug, Clone, Copy, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct NetConfig {
    /// Number of keypoints K (the vector head has 2·K channels).
    pub keypoints: i64,
    /// Channels of the first stage (stages have 1, 2, 4, 8 times this).
    pub base_channels: i64,
}

fn conv(p: nn::Path, cin: i64, cout: i64, k: i64, stride: i64, dilation: i64) -> nn::Conv2D {
    nn::conv2d(
        p,
        cin,
        cout,
        k,
        nn::ConvConfig {
            stride,
            padding: dilation * (k / 2),
            dilation,
            bias: false,
            ..Default::default()
        },
    )
}

/// conv–BN–ReLU.
#[derive(Debug)]
struct ConvBn {
    conv: nn::Conv2D,
    bn: nn::BatchNorm,
}

impl ConvBn {
    fn new(p: &nn::Path, cin: i64, cout: i64, stride: i64, dilation: i64) -> Self {
        Self {
            conv: conv(p / "conv", cin, cout, 3, stride, dilation),
            bn: nn::batch_norm2d(p / "bn", cout, Default::default()),
        }
    }
    fn forward(&self, x: &Tensor, train: bool) -> Tensor {
        x.apply(&self.conv).apply_t(&self.bn, train).relu()
    }
}

/// A basic residual block (two 3×3 convolutions, identity shortcut).
#[derive(Debug)]
struct Residual {
    a: ConvBn,
    conv: nn::Conv2D,
    bn: nn::BatchNorm,
}

impl Residual {
    fn new(p: &nn::Path, c: i64, dilation: i64) -> Self {
        Self {
            a: ConvBn::new(&(p / "a"), c, c, 1, dilation),
            conv: conv(p / "b", c, c, 3, 1, dilation),
            bn: nn::batch_norm2d(p / "bn", c, Default::default()),
        }
    }
    fn forward(&self, x: &Tensor, train: bool) -> Tensor {
        (self
            .a
            .forward(x, train)
            .apply(&self.conv)
            .apply_t(&self.bn, train)
            + x)
            .relu()
    }
}

/// The PVNet-style network.
#[derive(Debug)]
pub struct PvNet {
    cfg: NetConfig,
    stem: ConvBn,
    down1: ConvBn,
    res1: Residual,
    down2: ConvBn,
    res2: Residual,
    down3: ConvBn,
    res3a: Residual,
    res3b: Residual,
    up4: ConvBn,
    up2: ConvBn,
    up1: ConvBn,
    head: nn::Conv2D,
}

impl PvNet {
    /// Builds the network's variables under `p`.
    pub fn new(p: &nn::Path, cfg: NetConfig) -> Self {
        let c = cfg.base_channels;
        Self {
            cfg,
            stem: ConvBn::new(&(p / "stem"), 3, c, 1, 1),
            down1: ConvBn::new(&(p / "down1"), c, 2 * c, 2, 1),
            res1: Residual::new(&(p / "res1"), 2 * c, 1),
            down2: ConvBn::new(&(p / "down2"), 2 * c, 4 * c, 2, 1),
            res2: Residual::new(&(p / "res2"), 4 * c, 1),
            down3: ConvBn::new(&(p / "down3"), 4 * c, 8 * c, 2, 1),
            res3a: Residual::new(&(p / "res3a"), 8 * c, 2),
            res3b: Residual::new(&(p / "res3b"), 8 * c, 4),
            up4: ConvBn::new(&(p / "up4"), 8 * c + 4 * c, 4 * c, 1, 1),
            up2: ConvBn::new(&(p / "up2"), 4 * c + 2 * c, 2 * c, 1, 1),
            up1: ConvBn::new(&(p / "up1"), 2 * c + c, c, 1, 1),
            head: nn::conv2d(p / "head", c, 2 + 2 * cfg.keypoints, 1, Default::default()),
        }
    }

    /// The architecture.
    pub fn config(&self) -> NetConfig {
        self.cfg
    }

    /// Forward pass on `[B, 3, H, W]` (H, W multiples of 8, values normalised): returns
    /// segmentation logits `[B, 2, H, W]` and vectors `[B, 2K, H, W]`.
    pub fn forward(&self, x: &Tensor, train: bool) -> (Tensor, Tensor) {
        let out = self.forward_head(x, train);
        let seg = out.narrow(1, 0, 2);
        let vec = out.narrow(1, 2, 2 * self.cfg.keypoints);
        (seg, vec)
    }

    /// The head's output `[B, 2 + 2K, H, W]`: the segmentation logits, then the vectors.
    pub fn forward_head(&self, x: &Tensor, train: bool) -> Tensor {
        let s1 = self.stem.forward(x, train);
        let s2 = self.res1.forward(&self.down1.forward(&s1, train), train);
        let s4 = self.res2.forward(&self.down2.forward(&s2, train), train);
        let s8 = self.res3b.forward(
            &self.res3a.forward(&self.down3.forward(&s4, train), train),
            train,
        );
        let up = |x: &Tensor, like: &Tensor| {
            let s = like.size();
            x.upsample_bilinear2d([s[2], s[3]], false, None, None)
        };
        let d4 = self
            .up4
            .forward(&Tensor::cat(&[up(&s8, &s4), s4.shallow_clone()], 1), train);
        let d2 = self
            .up2
            .forward(&Tensor::cat(&[up(&d4, &s2), s2.shallow_clone()], 1), train);
        let d1 = self
            .up1
            .forward(&Tensor::cat(&[up(&d2, &s1), s1.shallow_clone()], 1), train);
        d1.apply(&self.head)
    }
}

impl ModuleT for PvNet {
    fn forward_t(&self, xs: &Tensor, train: bool) -> Tensor {
        let (s, v) = self.forward(xs, train);
        Tensor::cat(&[s, v], 1)
    }
}
