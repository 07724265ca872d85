// `semfuse experiment labelprop`: the label-propagation ablation of the paper's Table 5 in
// the simulator, with its Tables 4 and 6 (workflows/labelprop_experiment.hpp).
#include <iostream>

#include "commands.hpp"
#include "info_command.hpp"
#include "progress.hpp"
#include "semfuse/workflows/demo.hpp"
#include "semfuse/workflows/labelprop_experiment.hpp"

namespace semfuse::apps {

void addExperimentCommand(CLI::App& app, const GlobalOptions& global) {
  auto* exp = app.add_subcommand("experiment", "Experiments of the paper in the simulator");
  exp->require_subcommand(1);
  auto* cmd = exp->add_subcommand("labelprop", "The label-propagation ablation (paper Tables 4-6): data, pseudo-labels, one retraining per arm, evaluation on held-out flights");
  auto o = std::make_shared<workflows::ExperimentOptions>();
  o->source_model = workflows::kSourceModel;
  cmd->add_option("--out", o->out, "experiment folder (every step is cached in it: a second run resumes)")->capture_default_str();
  cmd->add_option("--config", o->config, "the arms, the sizes of each mode and the retraining recipe")->capture_default_str();
  cmd->add_flag("--quick", o->quick, "tiny sizes: every step in a few minutes (CI); the figures mean nothing");
  cmd->add_option("--source-model", o->source_model, "the source-domain network")->capture_default_str();
  cmd->add_option("--source-data", o->source_data, "source-domain scans, SemanticKITTI layout (default: simulated into OUT/source)");
  cmd->add_option("--arms", o->arms, "rows of Table 5 to run (default: all; the source row always)")->delimiter(',');
  cmd->add_option("--epochs", o->epochs, "training epochs per arm (default: the mode's)");
  cmd->add_option("--repeats", o->repeats, "training seeds of each repeated arm (default: the mode's)")->check(CLI::Range(1, 100));
  cmd->add_flag("--knn", o->knn, "RangeNet++ kNN vote in every network's back-projection on the held-out flights (results-knn.md; trainings shared)");
  cmd->add_option("--threads", o->threads, "LibTorch threads for training (0: all cores)")->capture_default_str();
  cmd->callback([o, &global] {
    ConsoleFeedback feedback;
    const workflows::ExperimentResults r = workflows::runLabelpropExperiment(*o, loadLabelSpace(global), feedback);
    feedback.finish();
    std::cout << "\n" << r.results_md << "\n" << (std::filesystem::path(o->out) / (o->knn ? "results-knn.md" : "results.md")).string() << "\n";
  });
}

}  // namespace semfuse::apps
