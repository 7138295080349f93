// The global_relaxation section: its schema (decoding, ranges, docs, digest), the option checks
// and the resolution of the multiview ICP's `auto` settings.
#include <algorithm>
#include <string>

#include "config/schema.h"
#include "pipeline/core/errors.h"
#include "stages/global_relaxation/pose_graph.h"

namespace s2m::relax {

const Schema<RelaxOptions>& relax_schema() {
  static const Schema<RelaxOptions> schema = [] {
    Schema<RelaxOptions> s(kStageName,
                           "Relax all scan poses at once over the pose graph of the accepted pairs (Ceres), "
                           "pruning inconsistent loop closures.");
    using O = RelaxOptions;
    s.option("fixed_scan", &O::fixed_scan,
             "scan whose pose stays identity (the world frame); empty = the first scan");
    s.choice("on_disconnected", &O::on_disconnected,
             {{"fail", OnDisconnected::kFail}, {"largest_component", OnDisconnected::kLargestComponent}},
             "graph in several pieces: fail (name the unconnected scans) or relax the largest piece only");
    s.choice("robust_loss", &O::robust_loss,
             {{"cauchy", RobustKernel::kCauchy},
              {"huber", RobustKernel::kHuber},
              {"tukey", RobustKernel::kTukey},
              {"none", RobustKernel::kNone}},
             "loss on every edge, spanning-tree edges included (an edge that alone holds the graph together "
             "keeps a zero residual)");
    s.option("robust_scale", &O::robust_scale, "whitened residual", Range::AtLeast(0),
             "scale of the robust loss; 0 = auto: max(1, 1.4826 x median whitened edge residual)");
    s.option("prune_threshold", &O::prune_threshold, "whitened residual", Range::AtLeast(0),
             "after convergence, remove the worst edge above this and re-solve, until none; 0 = no pruning");
    s.option("cycle_tolerance", &O::cycle_tolerance, "information_sigma", Range::AtLeast(0),
             "before solving, remove an edge that closes triangles of edges but none within this gap (at its "
             "overlap's centre) and cycle_rotation_deg; degenerate pairs and bridges are kept; 0 = off");
    s.option("cycle_rotation_deg", &O::cycle_rotation_deg, "degrees", Range::Closed(0, 180),
             "rotation gap a triangle of edges may leave and still close (cycle_tolerance)");
    s.option("max_iterations", &O::max_iterations, "", Range::Closed(1, 100000),
             "Ceres iterations per solve");
    s.option("information_sigma", &O::information_sigma, Range::Positive(),
             "point noise the pairs' information matrices are scaled by (whitened residual 1 = RMS "
             "displacement of one sigma)");
    s.option("undetermined_std", &O::undetermined_std, "information_sigma", Range::Positive(),
             "a scan whose pose std (translation, or rotation x its overlaps' radius) exceeds this many "
             "information_sigma is reported undetermined");
    s.choice("multiview_icp", &O::multiview_icp,
             {{"auto", MultiviewMode::kAuto}, {"true", MultiviewMode::kOn}, {"false", MultiviewMode::kOff}},
             "after the graph solve, refine all poses at once by point-level ICP against every overlapping "
             "scan; auto = when the scans are noise-limited (preprocess resolution > spacing)");
    s.choice(
        "model_fit", &O::model_fit, {{"set", ModelFitMode::kSet}, {"per_scan", ModelFitMode::kPerScan}},
        "with a project model: fit the registered scans to it as one rigid set (set), or then each "
        "scan alone from there (per_scan); scans the pose graph left unposed are placed alone either way");
    s.choice("multiview_metric", &O::multiview_metric,
             {{"point_to_plane", icp::Metric::kPointToPlane}, {"symmetric", icp::Metric::kSymmetric}},
             "multiview ICP residual: distance along the target normal, or along the sum of both normals");
    s.option("multiview_rounds", &O::multiview_rounds, "", Range::Closed(1, 1000),
             "multiview ICP re-association rounds at most (stops earlier once converged)");
    s.option("multiview_max_distance", &O::multiview_max_distance, Range::Positive(),
             "multiview ICP correspondence distance of the first round");
    s.option("multiview_min_distance", &O::multiview_min_distance, Range::Positive(),
             "multiview ICP distance of the last rounds (shrinks by 0.7 per round from the first)");
    s.option("multiview_max_points", &O::multiview_max_points, "points", Range::AtLeast(0),
             "points sampled per scan (evenly spaced) to look for partners; 0 = all");
    s.option("multiview_max_normal_angle_deg", &O::multiview_max_normal_angle_deg, "deg",
             Range::OpenClosed(0, 180), "multiview ICP drops correspondences whose normals differ more");
    s.option("multiview_reject_boundary", &O::multiview_reject_boundary,
             "multiview ICP drops correspondences at either scan's border (its noisiest points)");
    s.option("multiview_min_overlap", &O::multiview_min_overlap, "", Range::Closed(0, 1),
             "share of a scan's sample that must match another scan for the pair to take part");
    s.option("multiview_max_partners", &O::multiview_max_partners, "scans", Range::AtLeast(0),
             "multiview ICP pairs each scan with at most this many scans whose boxes meet its own, nearest "
             "centroid first (a pair counts when either picks the other); 0 = all");
    s.option("multiview_robust_scale", &O::multiview_robust_scale, Range::AtLeast(0),
             "Cauchy loss scale on the point residuals; 0 = plain least squares");
    return s;
  }();
  return schema;
}

void check_options(const RelaxOptions& o) {
  // Every option's range is the schema's; no rule here relates options to each other.
  if (const std::string problem = relax_schema().range_problem(o); !problem.empty())
    throw StageError(kStageName, problem);
}

bool multiview_runs(MultiviewMode mode, double resolution, double spacing) {
  if (mode != MultiviewMode::kAuto) return mode == MultiviewMode::kOn;
  return resolution > spacing;  // the rule preprocess re-samples noise-limited scans by
}

ResolvedMultiviewOptions resolve_multiview(const RelaxOptions& o, double resolution) {
  const bool needs_resolution = o.multiview_max_distance.automatic || o.multiview_min_distance.automatic ||
                                o.multiview_robust_scale.automatic;
  if (needs_resolution && !(resolution > 0))
    throw StageError(kStageName,
                     "multiview_*: 'auto' lengths need the scan resolution, which is unknown (<= 0)");
  ResolvedMultiviewOptions s;
  s.metric = o.multiview_metric;
  s.rounds = o.multiview_rounds;
  s.max_distance = o.multiview_max_distance.resolve(resolution);
  s.min_distance = o.multiview_min_distance.resolve(resolution);
  s.max_points = static_cast<size_t>(std::max(o.multiview_max_points, 0));
  s.max_normal_angle_deg = o.multiview_max_normal_angle_deg;
  s.min_overlap = o.multiview_min_overlap;
  s.max_partners = o.multiview_max_partners;
  s.reject_boundary = o.multiview_reject_boundary;
  s.robust_scale = o.multiview_robust_scale.resolve(resolution);
  // A round that moves no scan by 1/1000 of the final distance has nothing left to gain.
  s.translation_epsilon = 1e-3 * s.min_distance;
  check_multiview(s);
  return s;
}

}  // namespace s2m::relax
