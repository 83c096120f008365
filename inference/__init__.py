"""Model-side code that training and evaluation both use: batched greedy generation (`inference.generate`) and
decoding-and-scoring a validation subset (`inference.validation`)."""
