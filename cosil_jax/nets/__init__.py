"""Networks: the recurrent cells (GRU, LSTM), encoders, heads, DPFRL's particle belief, and the
distributions and behaviour policies over their outputs."""
