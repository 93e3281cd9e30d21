"""Learning: the one unroll, networks, pure losses, algorithms as (init, update), the one host trainer.

acting      THE unroll (training collection, evaluation, flights), episode summaries, the evaluator, the
            flight program and its host batcher
networks    the GCN policy and the MLP networks of the baselines (Flax), the Gaussian head
losses      pure loss functions of parameters and data (GPG's REINFORCE, PPO's clipped surrogate, GAE)
agents/     one module per algorithm: gpg, vpg, ppo; each builds an Agent (init, update, evaluation policy)
trainer     THE host loop: metrics.jsonl, evaluations, best checkpoint, held-out test, resume, Ctrl-C, progress
checkpoint  one msgpack checkpoint format for every algorithm
parallel    the world axis sharded over devices (jax.sharding), outputs fetched to the host
distributed several processes on jax.distributed: start-up, who writes, the check that all agree
"""
