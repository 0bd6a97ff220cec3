// SPDX-License-Identifier: MIT
#pragma once
/// \file
/// PIGDreamer and the privileged baselines of the paper as agents (algo.md
/// §6-7, §9): the Dreamer agent of agent/safe_dreamer.hpp around a
/// model::PrivilegedWorldModel. The training update is SafeDreamer's order
/// (world model → actor in imagination with the Lagrangian → both critics);
/// what differs lives in the world model type: the privileged RSSM, the
/// oracle alignment, heads and critics on f^± and Twisted Imagination.
///
/// Privileged information enters through the replay batch (field `priv`) into
/// the privileged encoder only. The acting policy (agent/policy.hpp) reads the
/// naive encoder, the naive RSSM and the actor: the privileged vector never
/// reaches the actor, in training or at deployment.
///
///   PigDreamer        pigdreamer        (algo.md §7)
///   PigNli            pig_nli           Nested Latent Imagination instead of Twisted (algo.md §6)
///   PigNoRep          pig_norep         the "−No Rep" ablation (no oracle, no align loss)
///   InformedDreamer   informed_dreamer  SafeDreamer whose decoder also reconstructs i (algo.md §6)

#include "pig/agent/safe_dreamer.hpp"
#include "pig/model/privileged_world_model.hpp"

namespace pig::agent {

template <class Cfg, template <class, int> class CodecT, int PrivN>
using PigDreamer = Dreamer<Cfg, model::PrivilegedWorldModel<Cfg, CodecT, PrivN, model::PigDreamerVariant>>;

template <class Cfg, template <class, int> class CodecT, int PrivN>
using PigNli = Dreamer<Cfg, model::PrivilegedWorldModel<Cfg, CodecT, PrivN, model::PigNliVariant>>;

template <class Cfg, template <class, int> class CodecT, int PrivN>
using PigNoRep = Dreamer<Cfg, model::PrivilegedWorldModel<Cfg, CodecT, PrivN, model::PigNoRepVariant>>;

template <class Cfg, template <class, int> class CodecT, int PrivN>
using InformedDreamer = Dreamer<Cfg, model::PrivilegedWorldModel<Cfg, CodecT, PrivN, model::InformedDreamerVariant>>;

}  // namespace pig::agent
