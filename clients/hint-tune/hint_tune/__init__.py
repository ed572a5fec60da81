"""``hint-tune``: make a hinter worth its calls by tuning the model on a teacher's answers.

``collect`` writes (request, answer) pairs as JSON lines from a teacher: a domain's oracle
(the BabyAI bot), any hint server, or a server's hint log; ``train`` fits a LoRA adapter on
them with the server's own prompt templates and the loss on the answer tokens alone; the
server serves it with ``hint-server --adapter``, and ``hint-eval`` measures it.
"""
